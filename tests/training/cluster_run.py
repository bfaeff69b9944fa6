"""A two-node Ray cluster on this machine, for tests/training/test_cluster.py.

    unshare --net -- python tests/training/cluster_run.py OUT

Run in a network namespace of its own, where the loopback is the only interface, so the
cluster can listen and connect on nothing else. It starts a head (``ray start --head``, 1
CPU) and a second node (``ray start --address=127.0.0.1:PORT``, 1 CPU, resource
``worker_node``), each ``--block``ed in a process group of its own; runs an RLlib training
with two env runners and a two-trial Tune sweep against it; stops both process groups, by
their ids; and writes ``OUT/summary.json``: the nodes, each command's exit code and time,
and any process of the cluster left alive. Every step has a deadline.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
PORT = 6379  # the namespace is empty: any port is free
ADDRESS = f"127.0.0.1:{PORT}"
NODES = """
import json, ray
ray.init(address="{address}", log_to_driver=False)
print(json.dumps([{{"id": n["NodeID"], "ip": n["NodeManagerAddress"], "resources": n["Resources"]}} for n in ray.nodes() if n["Alive"]]))
"""


def nodes() -> list[dict]:
    r = subprocess.run(
        [sys.executable, "-c", NODES.format(address=ADDRESS)], capture_output=True, text=True, timeout=60
    )
    return json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else []


def start(args: list[str], log: Path) -> subprocess.Popen:
    common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats", "--block"]
    return subprocess.Popen(
        [str(BIN / "ray"), "start", *args, *common],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def alive(group: int) -> list[int]:
    """The processes still running in process group ``group`` (zombies, exited but not yet
    reaped by their parent, are not running)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
                if os.getpgid(int(d.name)) == group and state != "Z":
                    found.append(int(d.name))
            except (OSError, IndexError):
                pass
    return found


def stop(p: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, 30), (signal.SIGKILL, 10)):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            return
        deadline = time.time() + wait
        while (p.poll() is None or alive(p.pid)) and time.time() < deadline:  # poll() reaps the leader
            time.sleep(0.5)
        if not alive(p.pid):
            return


def run(name: str, cmd: list[str], out: Path, timeout: float) -> dict:
    t0 = time.time()
    with (out / f"{name}.log").open("w") as log:
        try:
            code = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=timeout, cwd=ROOT).returncode
        except subprocess.TimeoutExpired:
            code = "timeout"
    return {"exit": code, "seconds": time.time() - t0}


def main() -> int:
    out = Path(sys.argv[1])
    sweep_file = Path(sys.argv[2])
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True, timeout=10)
    summary: dict = {"address": ADDRESS, "steps": {}}
    head = start(
        ["--head", f"--port={PORT}", "--include-dashboard=false", f"--temp-dir={out / 'ray'}"], out / "head.log"
    )
    worker = None
    try:
        deadline = time.time() + 90
        while not nodes() and time.time() < deadline:
            time.sleep(1)
        worker = start([f"--address={ADDRESS}", '--resources={"worker_node": 1}'], out / "worker.log")
        while len(found := nodes()) < 2 and time.time() < deadline + 60:
            time.sleep(1)
        summary["nodes"] = found
        summary["pids"] = {"head": head.pid, "worker": worker.pid}
        if len(found) == 2:
            small = [
                "--set",
                "num_envs=4",
                "--set",
                "ppo.n_steps=64",
                "--set",
                "ppo.batch_size=128",
                "--set",
                "ppo.n_epochs=1",
            ]
            summary["steps"]["rllib"] = run(
                "rllib",
                [
                    sys.executable,
                    "training/train_rllib.py",
                    "--config",
                    "training/configs/hover.toml",
                    "--seed",
                    "0",
                    "--out",
                    str(out / "rllib"),
                    "--address",
                    ADDRESS,
                    "--env-runners",
                    "2",
                    "--timesteps",
                    "768",
                    "--quiet",
                    *small,
                ],
                out,
                300,
            )
            summary["steps"]["sweep"] = run(
                "sweep",
                [
                    sys.executable,
                    "training/tune_sweep.py",
                    str(sweep_file),
                    "--out",
                    str(out / "sweep"),
                    "--storage",
                    str(out / "tune"),
                    "--address",
                    ADDRESS,
                    "--timesteps",
                    "512",
                    "--tasks",
                    "Hover",
                    "--eval-seeds",
                    "1000",
                    "1001",
                    "--quiet",
                ],
                out,
                300,
            )
    finally:
        for p in (worker, head):
            if p is not None:
                stop(p)
        summary["left_alive"] = {
            name: alive(p.pid) for name, p in (("head", head), ("worker", worker)) if p is not None
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
