"""The environment server under load (``flapmav bench-server``): concurrent clients, each
with its own world, stepping against a ``flapmav serve`` process, beside the same batches
stepped in process.

- **remote**: a ``flapmav serve`` subprocess on the loopback (one step thread per world),
  and ``clients`` client processes, each with a world of ``vehicles`` vehicles of ``task``.
  After a warm-up they start together (a barrier), and each sends ``steps`` Step requests
  through :meth:`flapmav_env.serving.remote.RemoteVectorEnv.step_arrays` (the path the SB3 adapter
  takes), with random actions in [-0.5, 0.5].
- **in process**: the same: ``clients`` threads, each with a
  :class:`flapmav_env.envs.FlapMavVectorEnv` of ``vehicles`` vehicles stepped on one thread
  (the Rust step releases the GIL, so the threads step side by side, as the server's worlds do).

- **handling**: the server's servicer called in process, without gRPC, on the same Step
  requests a client sends (unpacking the action, stepping the world, packing every
  observation the Gymnasium client asks for): what the server spends per request.
- **Rust client** (with ``rust_client``, the path of a built ``rust/flapmav-client``): one
  client in Rust stepping the same size of world for ``steps`` steps (the observations,
  rewards and flags, no info): the server's cost with a client that costs almost nothing.
- **no-op**: one client sending ``steps`` LeaveWorld requests while joined to nothing, which
  the server answers at once: the round trip of the gRPC stream and dm_env_rpc's envelopes
  alone, the floor under every remote Step.

Each case gives the vehicle-steps per second over all clients (from the common start to the
last client's end), and each request's latency at the client (the time of one Step: p50 and
p99 over all requests). The server's **overhead** is the remote case's p50 latency minus the
in-process p50 at the same number of clients, and its throughput as a share of in process.
Every process the benchmark starts is stopped by its id at the end, whatever happens.
"""

from __future__ import annotations

import multiprocessing as mp
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..envs import FlapMavVectorEnv, env_id_of, task_of
from ..serving.server import ServerProcess
from .throughput import cpu_name, versions

#: The columns of server_load.csv.
COLUMNS = (
    "mode",
    "clients",
    "vehicles",
    "steps",
    "vehicle_steps_per_s",
    "p50_ms",
    "p99_ms",
    "overhead_p50_ms",
    "share_of_in_process",
)
WARMUP_STEPS = 20


def _actions(rng: np.random.Generator, steps: int, shape: tuple[int, int]) -> np.ndarray:
    return rng.uniform(-0.5, 0.5, size=(steps, *shape)).astype(np.float32)


def _drive(env: Any, actions: np.ndarray, barrier: Any) -> tuple[float, float, np.ndarray]:
    """Warms up, waits for the others, steps through ``actions``: (start, end, latencies)."""
    env.reset(seed=0)
    for a in actions[:WARMUP_STEPS]:
        env.step_arrays(a)
    barrier.wait()
    latencies = np.empty(len(actions))
    start = time.perf_counter()
    for k, a in enumerate(actions):
        t = time.perf_counter()
        env.step_arrays(a)
        latencies[k] = time.perf_counter() - t
    return start, time.perf_counter(), latencies


def _remote_client(address: str, task: str, vehicles: int, steps: int, seed: int, barrier: Any, results: Any) -> None:
    from ..serving.remote import RemoteVectorEnv

    env = RemoteVectorEnv(address, task, vehicles, timeout_s=60.0)
    try:
        actions = _actions(np.random.default_rng(seed), steps, (vehicles, env.action_dim))
        results.put((seed, *_drive(env, actions, barrier)))
    finally:
        env.close()


def _summary(
    mode: str, clients: int, vehicles: int, steps: int, runs: list[tuple[float, float, np.ndarray]]
) -> dict[str, Any]:
    start = min(r[0] for r in runs)
    end = max(r[1] for r in runs)
    latencies = np.concatenate([r[2] for r in runs]) * 1e3
    return {
        "mode": mode,
        "clients": clients,
        "vehicles": vehicles,
        "steps": steps,
        "vehicle_steps_per_s": clients * vehicles * steps / (end - start),
        "p50_ms": float(np.percentile(latencies, 50)),
        "p99_ms": float(np.percentile(latencies, 99)),
        "overhead_p50_ms": None,
        "share_of_in_process": None,
    }


def in_process(task: str, clients: int, vehicles: int, steps: int) -> dict[str, Any]:
    """``clients`` threads stepping their own batch in this process."""
    barrier = threading.Barrier(clients)
    runs: list[Any] = [None] * clients

    def client(i: int) -> None:
        env = FlapMavVectorEnv(task_of(task), vehicles, threads=1)
        actions = _actions(np.random.default_rng(i), steps, (vehicles, env.action_dim))
        runs[i] = _drive(env, actions, barrier)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return _summary("in process", clients, vehicles, steps, runs)


def remote(address: str, task: str, clients: int, vehicles: int, steps: int, timeout_s: float) -> dict[str, Any]:
    """``clients`` client processes against the server at ``address``."""
    ctx = mp.get_context("spawn")
    barrier, results = ctx.Barrier(clients), ctx.Queue()
    procs = [
        ctx.Process(target=_remote_client, args=(address, task, vehicles, steps, i, barrier, results), daemon=True)
        for i in range(clients)
    ]
    for p in procs:
        p.start()
    try:
        runs = [results.get(timeout=timeout_s) for _ in procs]
    finally:
        for p in procs:
            p.join(10)
            if p.is_alive():
                p.kill()
                p.join(10)
    failed = [p.exitcode for p in procs if p.exitcode != 0]
    if failed:
        raise RuntimeError(f"{len(failed)} of {clients} clients failed (exit codes {failed})")
    return _summary("remote", clients, vehicles, steps, [r[1:] for r in runs])


def no_op(address: str, requests: int) -> dict[str, Any]:
    """The round trip of a request the server answers without work (LeaveWorld, joined to nothing)."""
    from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb

    from ..serving.remote import RemoteConnection

    with RemoteConnection(address) as conn:
        for _ in range(WARMUP_STEPS):
            conn.send(pb.LeaveWorldRequest())
        latencies = np.empty(requests)
        start = time.perf_counter()
        for k in range(requests):
            t = time.perf_counter()
            conn.send(pb.LeaveWorldRequest())
            latencies[k] = time.perf_counter() - t
        row = _summary("no-op request", 1, 0, requests, [(start, time.perf_counter(), latencies)])
    row["vehicle_steps_per_s"] = None
    return row


def handling(task: str, vehicles: int, steps: int) -> dict[str, Any]:
    """The servicer's own time per Step request, called in process (no gRPC)."""
    from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb

    from ..serving import wire
    from ..serving.remote import world_settings
    from ..serving.server import Servicer

    servicer = Servicer()
    with servicer.in_process() as conn:

        def send(**request: Any) -> Any:
            response = servicer.respond(conn, pb.EnvironmentRequest(**request))
            if response.WhichOneof("payload") == "error":
                raise RuntimeError(response.error.message)
            return response

        name = send(
            create_world=pb.CreateWorldRequest(settings=world_settings(task, vehicles, "next_step", {}))
        ).create_world.world_name
        send(join_world=pb.JoinWorldRequest(world_name=name))
        send(step=pb.StepRequest())
        names = ["observation", "reward", "terminated", "truncated", "info_table"]  # what RemoteVectorEnv asks
        uids = [wire.OBSERVATION_UID[n] for n in names]
        world = servicer.world(name)
        assert world is not None
        actions = _actions(np.random.default_rng(0), WARMUP_STEPS + steps, (vehicles, world.action_shape[1]))
        requests = []
        for a in actions:
            request = pb.EnvironmentRequest()
            wire.pack(a, request.step.actions[wire.ACTION_UID])
            request.step.requested_observations[:] = uids
            requests.append(request)
        for request in requests[:WARMUP_STEPS]:
            servicer.respond(conn, request)
        latencies = np.empty(steps)
        start = time.perf_counter()
        for k, request in enumerate(requests[WARMUP_STEPS:]):
            t = time.perf_counter()
            servicer.respond(conn, request)
            latencies[k] = time.perf_counter() - t
        return _summary("handling (no gRPC)", 1, vehicles, steps, [(start, time.perf_counter(), latencies)])


def rust(client: Path, address: str, task: str, vehicles: int, steps: int, timeout_s: float) -> dict[str, Any]:
    """The Rust client's own timing of its Steps (its last line: p50, p99 and total, in ms)."""
    args = [
        str(client),
        "--address",
        address,
        "--task",
        task,
        "--num-envs",
        str(vehicles),
        "--steps",
        str(steps),
        "--quiet",
    ]
    r = subprocess.run(args, capture_output=True, text=True, timeout=timeout_s)
    if r.returncode != 0:
        raise RuntimeError(f"{client} failed: {r.stderr.strip()}")
    words = next(line for line in r.stdout.splitlines() if line.startswith("latency_ms")).split()
    timing = dict(zip(words[1::2], map(float, words[2::2])))
    return {
        "mode": "remote, Rust client",
        "clients": 1,
        "vehicles": vehicles,
        "steps": steps,
        "vehicle_steps_per_s": vehicles * steps / (timing["total"] / 1e3),
        "p50_ms": timing["p50"],
        "p99_ms": timing["p99"],
        "overhead_p50_ms": None,
        "share_of_in_process": None,
    }


def run(
    task: str = env_id_of("Hover"),
    clients: tuple[int, ...] = (1, 8),
    vehicles: int = 64,
    steps: int = 1000,
    timeout_s: float = 600.0,
    rust_client: Path | None = None,
) -> list[dict[str, Any]]:
    """The rows of the benchmark: the no-op floor and the server's handling, then in
    process and remote for each number of clients, and the Rust client if given."""
    with ServerProcess() as server:
        rows = [no_op(server.address, steps), handling(task, vehicles, steps)]
        for n in clients:
            local = in_process(task, n, vehicles, steps)
            far = remote(server.address, task, n, vehicles, steps, timeout_s)
            far["overhead_p50_ms"] = far["p50_ms"] - local["p50_ms"]
            far["share_of_in_process"] = far["vehicle_steps_per_s"] / local["vehicle_steps_per_s"]
            rows += [local, far]
            if n == 1 and rust_client is not None:
                row = rust(rust_client, server.address, task, vehicles, steps, timeout_s)
                row["overhead_p50_ms"] = row["p50_ms"] - local["p50_ms"]
                row["share_of_in_process"] = row["vehicle_steps_per_s"] / local["vehicle_steps_per_s"]
                rows.append(row)
    return rows


def markdown(rows: list[dict[str, Any]], task: str) -> str:
    """The table of the server guide (docs/guides/server.md)."""
    lines = [
        f"| mode ({task}) | clients | vehicles each | requests each | vehicle-steps/s | p50 (ms) | p99 (ms) | p50 overhead (ms) | throughput, % of in process |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        over = "—" if r["overhead_p50_ms"] is None else f"{r['overhead_p50_ms']:.2f}"
        share = "—" if r["share_of_in_process"] is None else f"{100 * r['share_of_in_process']:.0f} %"
        rate = "—" if r["vehicle_steps_per_s"] is None else f"{r['vehicle_steps_per_s']:,.0f}"
        lines.append(
            f"| {r['mode']} | {r['clients']} | {r['vehicles']} | {r['steps']:,} | {rate} | "
            f"{r['p50_ms']:.2f} | {r['p99_ms']:.2f} | {over} | {share} |"
        )
    lines += ["", f"Machine: {cpu_name()}; {versions()}.", ""]
    return "\n".join(lines)


def write(out: Path, rows: list[dict[str, Any]], task: str) -> None:
    """server_load.csv and server_load.md in ``out``."""
    from ..study.tables import write_csv

    write_csv(out / "server_load.csv", rows, COLUMNS)
    (out / "server_load.md").write_text(markdown(rows, task))
