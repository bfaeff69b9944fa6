"""``flapmav serve``: the dm_env_rpc server (:mod:`flapmav_env.serving.server`) in the foreground,
until SIGINT or SIGTERM. It prints one line when it is ready (its address, with the port it
bound), logs one line per world created or destroyed on stderr, and on a signal stops
taking requests, destroys every world and exits with status 0.

``flapmav bench-server``: the load benchmark (:mod:`flapmav_env.benchmark.server_load`:
``server_load.csv`` and ``server_load.md``)."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from .common import CliError

#: The environment variable that may hold the token (a flag would show it in ``ps``).
TOKEN_ENV = "FLAPMAV_SERVER_TOKEN"


def _server_extra() -> Any:
    try:
        from ..serving import server
    except ImportError as e:
        raise CliError(f"this command needs the server extra (pip install -e .[server]): {e}") from None
    return server


def _token(args: argparse.Namespace) -> str | None:
    if args.token_file is not None:
        return Path(args.token_file).read_text().strip()
    return os.environ.get(TOKEN_ENV) or None


def cmd_serve(args: argparse.Namespace) -> None:
    server = _server_extra()
    try:
        limits = server.Limits(
            max_connections=args.max_connections,
            max_worlds=args.max_worlds,
            max_vehicles=args.max_vehicles,
            max_message_bytes=int(args.max_message_mib * 2**20),
            idle_timeout_s=args.idle_timeout_s,
        )
        security = server.Security(tls_cert=args.tls_cert, tls_key=args.tls_key, token=_token(args))
    except ValueError as e:
        raise CliError(str(e)) from None
    logging.basicConfig(level=logging.INFO, format="flapmav serve: %(asctime)s %(message)s", stream=sys.stderr)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    running = server.serve(
        args.address, limits=limits, security=security, allow_remote=args.allow_remote, world_threads=args.world_threads
    )
    tls = "TLS" if running.secure else "no TLS"
    token = "token required" if security.token is not None else "no token"
    print(f"flapmav serve: ready on {running.address} ({tls}, {token})", flush=True)
    stop.wait()
    worlds = running.servicer.world_count
    running.stop()
    print(f"flapmav serve: stopped ({worlds} world(s) destroyed)", flush=True)


def add_parsers(add: Any, finite: Any) -> None:
    """The ``serve`` and ``bench-server`` subcommands (``add`` is the parser's own helper).
    Without the server extra they are listed, and say what they need when run."""
    try:
        from ..serving.server import DEFAULT_ADDRESS, Limits
    except ImportError:
        for name in ("serve", "bench-server"):
            p = add(
                name, lambda args: _server_extra(), "(needs the server extra: pip install -e .[server])", config=False
            )
            p.add_argument("rest", nargs=argparse.REMAINDER)
        return

    limits = Limits()
    s = add(
        "serve",
        cmd_serve,
        "Serve flapmav worlds over dm_env_rpc (gRPC) until SIGINT or SIGTERM (needs the server extra).",
        config=False,
    )
    s.add_argument(
        "--address",
        default=DEFAULT_ADDRESS,
        metavar="HOST:PORT",
        help=f"where to listen (default {DEFAULT_ADDRESS}; port 0: any free port)",
    )
    s.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow an address off the loopback (then --tls-cert, --tls-key and a token are required)",
    )
    s.add_argument("--tls-cert", type=Path, metavar="PEM", help="TLS certificate (chain)")
    s.add_argument("--tls-key", type=Path, metavar="PEM", help="TLS private key")
    s.add_argument(
        "--token-file",
        type=Path,
        metavar="FILE",
        help=f"the token every call must carry (default: ${TOKEN_ENV}, if set)",
    )
    s.add_argument(
        "--max-connections",
        type=int,
        default=limits.max_connections,
        metavar="N",
        help=f"concurrent connections (default {limits.max_connections})",
    )
    s.add_argument(
        "--max-worlds",
        type=int,
        default=limits.max_worlds,
        metavar="N",
        help=f"worlds at once (default {limits.max_worlds})",
    )
    s.add_argument(
        "--max-vehicles",
        type=int,
        default=limits.max_vehicles,
        metavar="N",
        help=f"vehicles per world (default {limits.max_vehicles})",
    )
    s.add_argument(
        "--max-message-mib",
        type=finite,
        default=limits.max_message_bytes / 2**20,
        metavar="MIB",
        help=f"largest message (default {limits.max_message_bytes / 2**20:g} MiB)",
    )
    s.add_argument(
        "--idle-timeout-s",
        type=finite,
        default=limits.idle_timeout_s,
        metavar="S",
        help=f"close a connection silent this long, with its worlds (default {limits.idle_timeout_s:g} s)",
    )
    s.add_argument(
        "--world-threads",
        type=int,
        default=1,
        metavar="N",
        help="step threads per world (default 1: worlds step side by side; 0: all cores)",
    )

    from ..envs import env_id_of

    b = add(
        "bench-server",
        cmd_bench_server,
        "The server under load: concurrent clients against flapmav serve, beside stepping in process (needs the server extra).",
        config=False,
    )
    b.add_argument("--out", default="results/server", metavar="DIR", help="output folder (default results/server)")
    b.add_argument(
        "--task",
        default=env_id_of("Hover"),
        metavar="ID",
        help=f"the worlds' environment (default {env_id_of('Hover')})",
    )
    b.add_argument(
        "--clients",
        type=int,
        nargs="+",
        default=[1, 8],
        metavar="N",
        help="concurrent clients, one case each (default 1 8)",
    )
    b.add_argument("--vehicles", type=int, default=64, metavar="N", help="vehicles per client's world (default 64)")
    b.add_argument("--steps", type=int, default=1000, metavar="N", help="Step requests per client (default 1000)")
    b.add_argument(
        "--rust-client",
        type=Path,
        metavar="PATH",
        help="also time the Rust client (a built rust/flapmav-client binary) with one world",
    )


def cmd_bench_server(args: argparse.Namespace) -> None:
    _server_extra()
    from ..benchmark import server_load
    from ..envs import task_of

    for name in ("vehicles", "steps"):
        if getattr(args, name) < 1:
            raise CliError(f"--{name} = {getattr(args, name)} is outside the allowed range [1, inf)")
    if any(n < 1 for n in args.clients):
        raise CliError(f"--clients = {args.clients} must all be in the allowed range [1, inf)")
    task_of(args.task)  # a ValueError names the allowed ids
    if args.rust_client is not None and not Path(args.rust_client).is_file():
        raise CliError(
            f"--rust-client = {str(args.rust_client)!r} is not a file (cargo build --release --manifest-path rust/flapmav-client/Cargo.toml)"
        )
    rows = server_load.run(args.task, tuple(args.clients), args.vehicles, args.steps, rust_client=args.rust_client)
    out = Path(args.out)
    server_load.write(out, rows, args.task)
    print((out / "server_load.md").read_text(), end="")
    print(f"wrote {out}/server_load.csv and .md")
