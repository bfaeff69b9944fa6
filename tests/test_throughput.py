"""The throughput benchmark's NumPy reference and its CSV (correctness only, no timing)."""

import csv
import math
import subprocess
import sys

import numpy as np

import flapmav_env as fm
from flapmav_env import _core
from flapmav_env.numpy_ref import NumpyVehicles
from flapmav_env.throughput import COLUMNS


def perturbed_states(n, seed=0):
    rng = np.random.default_rng(seed)
    s = np.tile(_core.hover_state(), (n, 1))
    s[:, 0:3] += rng.normal(0, 0.01, (n, 3))
    s[:, 3:6] += rng.normal(0, 0.05, (n, 3))
    s[:, 10:13] += rng.normal(0, 0.2, (n, 3))
    s[:, [13, 17]] += rng.normal(0, 0.05, (n, 2))
    return s


def test_the_numpy_reference_is_the_rust_model():
    p = fm.Params()
    k = fm.trim().k_op
    cmd = dict(krot=0.8 * k, psi0=0.1, omega=p.stroke_omega * 1.05, split=0.45, bias=0.05)
    states = perturbed_states(5)
    rust = states.copy()
    _core.step_vehicles(rust, cycles=2, threads=1, **cmd)
    ref = NumpyVehicles(p, states, cmd["krot"], cmd["psi0"], cmd["omega"], cmd["split"], cmd["bias"])
    ref.step_cycle()
    ref.step_cycle()
    np.testing.assert_allclose(ref.y, rust, rtol=1e-9, atol=1e-12)


def test_the_fast_path_equals_the_plain_path_on_any_thread_count_and_batch_size():
    k = fm.trim().k_op
    cmd = dict(krot=k, psi0=-0.05, omega=fm.Params().stroke_omega, split=0.5, bias=0.0)
    states = perturbed_states(19, seed=1)

    def run(s, threads, plain=False):
        s = s.copy()
        _core.step_vehicles(s, cycles=2, threads=threads, plain=plain, **cmd)
        return s

    fast = run(states, 1)
    for threads in (2, 3):  # bit for bit on any thread count
        np.testing.assert_array_equal(run(states, threads), fast)
    # Vehicle by vehicle (batch size 1): bit for bit. Against the plain path: within 1e-12.
    one_by_one = np.vstack([run(states[i : i + 1], 1) for i in range(19)])
    np.testing.assert_array_equal(one_by_one, fast)
    np.testing.assert_allclose(run(states, 2, plain=True), fast, rtol=1e-12, atol=1e-15)


def test_bench_throughput_writes_its_csv(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "flapmav_env", "bench-throughput", "--out", str(tmp_path), "--budget", "0.01", "--repeats", "2", "--max-batch", "16", "--quiet"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    with (tmp_path / "throughput.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert set(COLUMNS) <= set(rows[0])
    assert {row["implementation"] for row in rows} == {"rust-core", "python-vec", "numpy"}
    for row in rows:
        assert float(row["cycles_per_s"]) > 0 and math.isfinite(float(row["lift_rel_error"]))
    default = [row for row in rows if row["substeps"] == "160"]
    assert all(float(row["lift_rel_error"]) < 1e-4 for row in default)
    assert (tmp_path / "throughput.png").stat().st_size > 0
    md = (tmp_path / "throughput.md").read_text()
    assert "at batch 1 through Python" in md and "FMA peak" in md
