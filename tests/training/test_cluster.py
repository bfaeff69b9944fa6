"""A real two-node Ray cluster on this machine (tests/training/cluster_run.py): RLlib's env
runners and Tune's trials run on both nodes, with finite metrics, and every process the
test started is stopped. The cluster runs in a network namespace whose only interface is
the loopback, so it listens and connects on nothing else. Bounded: each command has a
deadline, and the whole in 15 minutes.

Needs the ``scale`` extra and ``unshare`` (util-linux) with the right to make a network
namespace (root, as in CI)."""

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.training.small import sweep_file

pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")

HERE = Path(__file__).resolve().parent
SWEEP = sweep_file("hover_w{env.w_energy}", '"env.w_energy" = [1.0, 4.0]')


def _can_unshare() -> bool:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    return subprocess.run(["unshare", "--net", "--", "true"], capture_output=True, timeout=10).returncode == 0


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if not _can_unshare():
        pytest.skip("no network namespace here (unshare --net): the cluster must not listen beyond the loopback")
    out = tmp_path_factory.mktemp("cluster")
    (out / "sweep.toml").write_text(SWEEP)
    r = subprocess.run(
        ["unshare", "--net", "--", sys.executable, str(HERE / "cluster_run.py"), str(out), str(out / "sweep.toml")],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads((out / "summary.json").read_text())
    logs = {p.name: p.read_text()[-3000:] for p in out.glob("*.log")}
    return out, summary, logs


def test_the_cluster_has_two_nodes_and_is_stopped(cluster):
    out, summary, logs = cluster
    nodes = summary["nodes"]
    assert len(nodes) == 2, logs
    assert {n["ip"] for n in nodes} == {"127.0.0.1"}
    assert sum("worker_node" in n["resources"] for n in nodes) == 1
    assert summary["left_alive"] == {"head": [], "worker": []}
    # Nothing of the cluster outlives the test: no process runs from its temp dir.
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(out / "ray") not in ps


def test_rllib_sampled_on_both_nodes(cluster):
    out, summary, logs = cluster
    assert summary["steps"]["rllib"]["exit"] == 0, logs.get("rllib.log")
    meta = json.loads((out / "rllib" / "train_meta.json").read_text())
    remote = meta["env_runner_nodes"][1:]  # the first is the driver's local runner
    assert sorted(remote) == sorted(n["id"] for n in summary["nodes"])
    with (out / "rllib" / "progress.csv").open() as fh:
        rows = fh.read().splitlines()[1:]
    assert len(rows) == 3 and meta["timesteps"] >= 768
    values = [float(v) for row in rows for v in row.split(",") if v]
    assert values and all(math.isfinite(v) for v in values)


def test_the_sweep_ran_on_both_nodes_and_wrote_the_combined_table(cluster):
    out, summary, logs = cluster
    assert summary["steps"]["sweep"]["exit"] == 0, logs.get("sweep.log")
    trials = []
    for result in (out / "tune" / "sweep").glob("*/result.json"):
        trials.append([json.loads(line) for line in result.read_text().splitlines()])
    assert len(trials) == 2
    assert {t[-1]["node_id"] for t in trials} == {n["id"] for n in summary["nodes"]}
    assert all(t[-1]["done"] and math.isfinite(t[-1]["ep_rew_mean"]) for t in trials)
    table = (out / "sweep" / "evaluation" / "evaluation.md").read_text()
    assert "| Hover | PPO-MIM w1 (Hover) | 1 × 2 |" in table and "| Hover | PPO-MIM w4 (Hover) | 1 × 2 |" in table
    assert "nan" not in table.lower()
