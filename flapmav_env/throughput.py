"""``flapmav bench-throughput``: how many stroke cycles per second, and how accurate.

Measures, on this machine, in one run, and writes ``throughput.csv`` (one row per
measurement) and ``throughput.md`` into the output folder:

- ``rust-core``: the full vehicle (two wings and the body), fixed hover commands, hover
  airflow, stepped in Rust (:func:`flapmav_env._core.step_vehicles`, timed inside Rust), for
  batch sizes 1 to 4096, on 1 thread and on all cores; and at batch 1024 for several
  substep settings.
- ``python-vec``: ``gymnasium.make_vec("FlapMAV-Hover-v0", num_envs=B).step`` with random
  actions: what the binding, the observation and the numpy copies cost on top.
- ``numpy``: the same model in NumPy, vectorised over the batch
  (:mod:`flapmav_env.numpy_ref`), same substeps, same machine.
- the accuracy of each substep setting: the stroke-averaged lift and thrust of one wing
  (k_op, psi0 = -10 deg) against a converged integration (4000 substeps; the tests hold the
  integrator to scipy's DOP853 at rtol 1e-11). A speed is always reported with its error.

Columns: implementation, threads, batch, substeps, cycles_per_s (vehicle stroke cycles per
second), sim_s_per_s (simulated seconds per wall second), lift_rel_error,
thrust_rel_error, cpu, versions.
"""

from __future__ import annotations

import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .numpy_ref import NumpyVehicles
from .tables import write_csv

BATCHES = (1, 16, 256, 1024, 4096)
SUBSTEPS = (80, 100, 120, 160, 200)
COLUMNS = (
    "implementation",
    "threads",
    "batch",
    "substeps",
    "cycles_per_s",
    "sim_s_per_s",
    "lift_rel_error",
    "thrust_rel_error",
    "cpu",
    "versions",
)


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()} ({os.cpu_count()} cores)"
    except OSError:
        pass
    return f"{platform.processor() or 'unknown'} ({os.cpu_count()} cores)"


def versions() -> str:
    import gymnasium

    return f"flapmav {_core.__version__}; numpy {np.__version__}; gymnasium {gymnasium.__version__}; python {platform.python_version()}"


def accuracy(substeps: int) -> tuple[float, float]:
    """Relative errors of stroke-averaged lift and thrust at ``substeps`` per cycle."""
    k_op = _core.trim().k_op
    psi0 = math.radians(-10)
    ref = _core.stroke_average(k_op, psi0, params=_core.Params(substeps_per_cycle=4000))
    got = _core.stroke_average(k_op, psi0, params=_core.Params(substeps_per_cycle=substeps))
    return abs(got.lift_N / ref.lift_N - 1), abs(got.thrust_N / ref.thrust_N - 1)


def _states(batch: int) -> np.ndarray:
    return np.tile(_core.hover_state(), (batch, 1))


def rust_core(batch: int, threads: int, substeps: int, budget: float) -> float:
    """Vehicle stroke cycles per second of the Rust core."""
    params = _core.Params(substeps_per_cycle=substeps)
    k_op = _core.trim().k_op
    kw: dict[str, Any] = dict(krot=k_op, psi0=0.0, omega=params.stroke_omega, split=0.5, bias=0.0, threads=threads, params=params)
    states = _states(batch)
    elapsed = _core.step_vehicles(states, cycles=1, **kw)  # warm up, and size the run
    cycles = max(1, min(200, int(budget / max(elapsed, 1e-6))))
    elapsed = _core.step_vehicles(states, cycles=cycles, **kw)
    return batch * cycles / elapsed


def python_vec(batch: int, budget: float) -> float:
    """Vehicle stroke cycles per second through gymnasium.make_vec(...).step."""
    import gymnasium as gym

    env = gym.make_vec("FlapMAV-Hover-v0", num_envs=batch, max_error_m=1e6)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    dim = int(np.prod(env.single_action_space.shape or (1,)))
    actions = rng.uniform(-0.2, 0.2, size=(64, batch, dim)).astype(np.float32)
    env.step(actions[0])
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < budget or steps < 2:
        env.step(actions[steps % 64])
        steps += 1
    return batch * steps / (time.perf_counter() - t0)


def numpy_vec(batch: int, budget: float) -> float:
    """Vehicle stroke cycles per second of the NumPy reference."""
    params = _core.Params()
    k_op = _core.trim().k_op
    ref = NumpyVehicles(params, _states(batch), k_op, 0.0, params.stroke_omega, 0.5, 0.0)
    cycles, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < budget or cycles < 1:
        ref.step_cycle()
        cycles += 1
    return batch * cycles / (time.perf_counter() - t0)


def run(out: Path, *, batches: tuple[int, ...] = BATCHES, budget: float = 1.0, progress: bool = True) -> list[dict[str, Any]]:
    """Runs every measurement and writes throughput.csv and throughput.md into ``out``."""
    from tqdm import tqdm

    cores = os.cpu_count() or 1
    default = _core.Params().substeps_per_cycle
    period = 2 * math.pi / _core.Params().stroke_omega
    err = {n: accuracy(n) for n in {*SUBSTEPS, default}}
    jobs: list[tuple[str, int, int, int]] = []
    for threads in sorted({1, cores}):
        jobs += [("rust-core", threads, b, default) for b in batches]
    jobs += [("rust-core", cores, 1024, n) for n in SUBSTEPS if n != default and 1024 in batches]
    jobs += [("python-vec", cores, b, default) for b in batches if b <= 1024]
    jobs += [("numpy", 1, b, default) for b in batches if b <= 1024]
    rows = []
    cpu, vers = cpu_name(), versions()
    for impl, threads, batch, substeps in tqdm(jobs, desc="throughput", unit="run", disable=not progress):
        if impl == "rust-core":
            rate = rust_core(batch, threads, substeps, budget)
        elif impl == "python-vec":
            rate = python_vec(batch, budget)
        else:
            rate = numpy_vec(batch, budget)
        lift_err, thrust_err = err[substeps]
        rows.append(
            {
                "implementation": impl,
                "threads": threads,
                "batch": batch,
                "substeps": substeps,
                "cycles_per_s": rate,
                "sim_s_per_s": rate * period,
                "lift_rel_error": lift_err,
                "thrust_rel_error": thrust_err,
                "cpu": cpu,
                "versions": vers,
            }
        )
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "throughput.csv", rows, COLUMNS)
    (out / "throughput.md").write_text(markdown_table(rows))
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The measurements, and the Rust core against NumPy at equal batch and substeps."""
    lines = [
        f"Machine: {rows[0]['cpu']}; {rows[0]['versions']}.",
        "",
        "| implementation | threads | batch | substeps | cycles/s | simulated s per s | µs per cycle | lift error | thrust error |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['implementation']} | {r['threads']} | {r['batch']} | {r['substeps']} | {r['cycles_per_s']:,.0f} "
            f"| {r['sim_s_per_s']:,.1f} | {1e6 / r['cycles_per_s']:,.1f} | {r['lift_rel_error']:.1e} | {r['thrust_rel_error']:.1e} |"
        )
    numpy = {r["batch"]: r["cycles_per_s"] for r in rows if r["implementation"] == "numpy"}
    cores = max(r["threads"] for r in rows)
    fast = {r["batch"]: r["cycles_per_s"] for r in rows if r["implementation"] == "rust-core" and r["threads"] == cores and r["substeps"] == rows[0]["substeps"]}
    one = {r["batch"]: r["cycles_per_s"] for r in rows if r["implementation"] == "rust-core" and r["threads"] == 1}
    common = sorted(set(numpy) & set(fast) & set(one))
    if common:
        lines += ["", f"| batch | Rust, 1 thread / NumPy | Rust, {cores} threads / NumPy |", "|---:|---:|---:|"]
        for b in common:
            lines.append(f"| {b} | {one[b] / numpy[b]:.1f}x | {fast[b] / numpy[b]:.1f}x |")
    return "\n".join(lines) + "\n"
