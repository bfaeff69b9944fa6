"""The throughput benchmark's measurement (``flapmav bench-throughput``): how many stroke
cycles per second, how accurate, and how close to the machine's limit.

:func:`run` measures, on this machine, in one run, and writes ``throughput.csv`` (one row
per measurement) and ``throughput.md`` into the output folder (the command draws
``throughput.png`` from the rows, :mod:`flapmav_env.plots.throughput`):

- ``rust-core``: the full vehicle (two wings and the body), fixed hover commands, hover
  airflow, stepped in Rust (:func:`flapmav_env._core.time_step_batch`, timed inside Rust), for
  batch sizes 1 to 4096, on 1 thread and on all cores; and at batch 1024 on all cores for
  every substep setting.
- ``python-vec``: ``gymnasium.make_vec("FlapMAV-Hover-v<N>", num_envs=B).step`` with random
  actions: what the binding, the observation, the reward and the numpy copies cost on top.
  ``python-vec-scfm`` is the same with ``actuation="scfm"`` (every vehicle its own stroke
  frequency and splits), ``python-vec-relative`` with ``airflow = "relative"``,
  ``python-vec-randomized`` with every vehicle its own mass, spring gain, pitch damping and
  wing inertia (``randomize``, drawn per episode).
- ``python-sb3``: ``flapmav_env.envs.sb3.FlapMavVecEnv(...).step``, the SB3 adapter (needs the
  ``train`` extra; left out without it).
- ``numpy``: the same model in NumPy, vectorised over the batch
  (:mod:`flapmav_env.benchmark.numpy_ref`), on the same machine: at the default substeps
  for every batch, and at batch 1024 for every substep setting, so that each Rust row at
  batch 1024 has its NumPy row at the same batch and substeps.
- the accuracy of each substep setting: the stroke-averaged lift, thrust and stroke power
  of one wing (k_op, psi0 = -10 deg) against a converged integration (4000 substeps; the
  tests hold the integrator to scipy's DOP853 at rtol 1e-11). A speed is always reported
  with its error.
- the machine's ceiling: :func:`flapmav_env._core.peak_gflops`, a kernel of fused
  multiply-adds in the widest build the CPU runs, on 1 thread and on all cores.

Each rate is the best of ``repeats`` rounds (the time of a round is ``budget / repeats``),
and the rounds take turns across all cases: on a shared virtual machine a neighbour's
burst slows a round, never speeds it up.

Columns: implementation, threads, batch, substeps, cycles_per_s (vehicle stroke cycles per
second), sim_s_per_s (simulated seconds per wall second), lift_rel_error,
thrust_rel_error, stroke_power_rel_error, build (the kernels' instruction set), cpu,
versions.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs import env_id_of
from ..study.tables import cpu_model, write_csv
from .numpy_ref import NumpyVehicles

BATCHES = (1, 16, 256, 1024, 4096)
#: Seconds per case, all rounds together, and the number of rounds (see :func:`run`).
BUDGET_S = 2.0
REPEATS = 5
SUBSTEPS = (60, 70, 80, 100, 120, 160, 200)
#: The batch of the throughput targets (issue 5), and the NumPy comparison at every substep setting.
TARGET_BATCH = 1024
#: The targets: cycles per second at TARGET_BATCH on all cores, with the stroke-averaged
#: error under ERROR_CEILING; the ratio to NumPy there; microseconds per cycle at batch 1
#: through Python.
TARGET_CYCLES_PER_S = 1e5
ERROR_CEILING = 1e-4
TARGET_NUMPY_RATIO = 30.0
TARGET_PYTHON_US = 100.0
#: The throughput issue's target for the core: cycles per second at TARGET_BATCH on all
#: cores with lift, thrust and stroke power all within ACCURATE_ERROR.
TARGET_ACCURATE_CYCLES_PER_S = 2.5e5
ACCURATE_ERROR = 1e-5
COLUMNS = (
    "implementation",
    "threads",
    "batch",
    "substeps",
    "cycles_per_s",
    "sim_s_per_s",
    "lift_rel_error",
    "thrust_rel_error",
    "stroke_power_rel_error",
    "build",
    "cpu",
    "versions",
)


def cpu_name() -> str:
    return f"{cpu_model()} ({os.cpu_count()} cores)"


def versions() -> str:
    import gymnasium

    return f"flapmav {_core.__version__}; numpy {np.__version__}; gymnasium {gymnasium.__version__}; python {platform.python_version()}"


def default_substeps() -> int:
    """The core's default substeps per cycle: the setting of most rows."""
    return _core.Params().substeps_per_cycle


def accuracy(substeps: int) -> tuple[float, float, float]:
    """Relative errors of stroke-averaged lift, thrust and stroke power at ``substeps`` per cycle."""
    k_op = _core.trim().k_op
    psi0 = math.radians(-10)
    ref = _core.stroke_average(k_op, psi0, params=_core.Params(substeps_per_cycle=4000))
    got = _core.stroke_average(k_op, psi0, params=_core.Params(substeps_per_cycle=substeps))
    return (
        abs(got.lift_N / ref.lift_N - 1),
        abs(got.thrust_N / ref.thrust_N - 1),
        abs(got.stroke_power_W / ref.stroke_power_W - 1),
    )


def _states(batch: int) -> np.ndarray:
    return np.tile(_core.hover_start(), (batch, 1))


Meter = Callable[[float], float]
"""Measures a rate (vehicle stroke cycles per second) over about the given seconds."""


def rust_core(batch: int, threads: int, substeps: int) -> Meter:
    """The Rust core's rate (timed inside Rust)."""
    params = _core.Params(substeps_per_cycle=substeps)
    k_op = _core.trim().k_op
    kw: dict[str, Any] = dict(
        krot=k_op, psi0=0.0, omega=params.stroke_omega, split=0.5, bias=0.0, threads=threads, params=params, plain=False
    )
    states = _states(batch)
    first = _core.time_step_batch(states, cycles=1, **kw)  # warm up, and size a round

    def measure(seconds: float) -> float:
        cycles = max(1, min(1000, int(seconds / max(first, 1e-6))))
        return batch * cycles / _core.time_step_batch(states, cycles=cycles, **kw)

    return measure


#: The Python paths: implementation name -> (SB3 adapter?, environment keyword arguments,
#: model parameters other than the defaults).
PYTHON_PATHS: dict[str, tuple[bool, dict[str, Any], dict[str, Any]]] = {
    "python-vec": (False, {}, {}),
    "python-vec-scfm": (False, {"actuation": "scfm"}, {}),
    "python-vec-relative": (False, {}, {"airflow": "relative"}),
    "python-vec-randomized": (False, {"randomize": {"m_body": 0.2, "k_rot_gain": 0.2, "b_psi": 0.5, "j_psi": 0.2}}, {}),
    "python-sb3": (True, {}, {}),
}


def sb3_available() -> bool:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


def python_vec(batch: int, impl: str = "python-vec") -> Meter:
    """The rate through gymnasium.make_vec(...).step (or the SB3 adapter's step) with small
    random actions; see ``PYTHON_PATHS``."""
    import gymnasium as gym

    sb3, settings, params = PYTHON_PATHS[impl]
    kwargs: dict[str, Any] = dict(settings, max_error_m=1e6, params=_core.Params(**params))
    if sb3:
        from ..envs.sb3 import FlapMavVecEnv

        env: Any = FlapMavVecEnv(env_id_of("Hover"), batch, **kwargs)
        env.reset()
        dim = int(np.prod(env.action_space.shape or (1,)))
    else:
        env = gym.make_vec(env_id_of("Hover"), num_envs=batch, **kwargs)
        env.reset(seed=0)
        dim = int(np.prod(env.single_action_space.shape or (1,)))
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, size=(64, batch, dim)).astype(np.float32)
    env.step(actions[0])

    def measure(seconds: float) -> float:
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds or steps < 2:
            env.step(actions[steps % 64])
            steps += 1
        return batch * steps / (time.perf_counter() - t0)

    return measure


def numpy_vec(batch: int, substeps: int) -> Meter:
    """The NumPy reference's rate."""
    params = _core.Params(substeps_per_cycle=substeps)
    k_op = _core.trim().k_op
    ref = NumpyVehicles(params, _states(batch), k_op, 0.0, params.stroke_omega, 0.5, 0.0)

    def measure(seconds: float) -> float:
        cycles, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds or cycles < 1:
            ref.step_cycle()
            cycles += 1
        return batch * cycles / (time.perf_counter() - t0)

    return measure


def run(
    out: Path,
    *,
    batches: tuple[int, ...] = BATCHES,
    budget: float = BUDGET_S,
    repeats: int = REPEATS,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Runs every measurement, writes throughput.csv and .md into ``out`` and returns the rows.

    The measurements take turns: each of ``repeats`` rounds measures every case once for
    ``budget / repeats`` seconds, and a case's rate is its best round. A slow spell of a
    shared machine then costs one round of many cases, not every round of one.
    """
    from tqdm import tqdm

    if not (math.isfinite(budget) and budget > 0):
        raise ValueError(f"budget = {budget} is outside the allowed range (0, inf) s")
    if repeats < 1:
        raise ValueError(f"repeats = {repeats} is outside the allowed range [1, inf)")
    cores = os.cpu_count() or 1
    default = default_substeps()
    period = 2 * math.pi / _core.Params().stroke_omega
    err = {n: accuracy(n) for n in {*SUBSTEPS, default}}
    others = [n for n in sorted({*SUBSTEPS, default}) if n != default] if TARGET_BATCH in batches else []
    jobs: list[tuple[str, int, int, int]] = []
    for threads in sorted({1, cores}):
        jobs += [("rust-core", threads, b, default) for b in batches]
    jobs += [("rust-core", cores, TARGET_BATCH, n) for n in others]
    jobs += [("python-vec", cores, b, default) for b in batches if b <= TARGET_BATCH]
    jobs += [("python-sb3", cores, b, default) for b in batches if b <= TARGET_BATCH and sb3_available()]
    jobs += [
        (impl, cores, b, default)
        for impl in ("python-vec-scfm", "python-vec-relative", "python-vec-randomized")
        for b in batches
        if 16 <= b <= 256
    ]
    jobs += [("numpy", 1, b, default) for b in batches if b <= TARGET_BATCH]
    jobs += [("numpy", 1, TARGET_BATCH, n) for n in others]
    meters: dict[tuple[str, int, int, int], Meter] = {}
    best = dict.fromkeys(jobs, 0.0)
    peak = dict.fromkeys(sorted({1, cores}), 0.0)
    with tqdm(total=repeats * (len(jobs) + len(peak)), desc="throughput", unit="run", disable=not progress) as bar:
        for _ in range(repeats):
            for job in jobs:
                impl, threads, batch, substeps = job
                if job not in meters:
                    if impl == "rust-core":
                        meters[job] = rust_core(batch, threads, substeps)
                    elif impl in PYTHON_PATHS:
                        meters[job] = python_vec(batch, impl)
                    else:
                        meters[job] = numpy_vec(batch, substeps)
                best[job] = max(best[job], meters[job](budget / repeats))
                bar.update()
            for threads in peak:
                peak[threads] = max(peak[threads], _core.peak_gflops(threads, seconds=budget / repeats))
                bar.update()
    rows = []
    cpu, vers, build = cpu_name(), versions(), _core.instruction_set()
    for job in jobs:
        impl, threads, batch, substeps = job
        lift_err, thrust_err, power_err = err[substeps]
        rows.append(
            {
                "implementation": impl,
                "threads": threads,
                "batch": batch,
                "substeps": substeps,
                "cycles_per_s": best[job],
                "sim_s_per_s": best[job] * period,
                "lift_rel_error": lift_err,
                "thrust_rel_error": thrust_err,
                "stroke_power_rel_error": power_err,
                "build": build,
                "cpu": cpu,
                "versions": vers,
            }
        )
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "throughput.csv", rows, COLUMNS)
    (out / "throughput.md").write_text(markdown(rows, peak, default))
    return rows


def pick(rows: list[dict[str, Any]], impl: str, **match: int) -> list[dict[str, Any]]:
    """The rows of implementation ``impl`` whose columns equal ``match``."""
    return [r for r in rows if r["implementation"] == impl and all(r[k] == v for k, v in match.items())]


def markdown(rows: list[dict[str, Any]], peak: dict[int, float], default: int) -> str:
    """The measurements, the ratios to NumPy, the targets and the ceiling, as Markdown."""
    cores = max(r["threads"] for r in rows)
    lines = [
        f"Machine: {rows[0]['cpu']}, kernels built for {rows[0]['build']}; {rows[0]['versions']}. "
        "Each rate is the best of its rounds.",
        "",
        "| implementation | threads | batch | substeps | cycles/s | simulated s per s | µs per cycle | lift error | thrust error | stroke power error |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['implementation']} | {r['threads']} | {r['batch']} | {r['substeps']} | {r['cycles_per_s']:,.0f} "
            f"| {r['sim_s_per_s']:,.1f} | {1e6 / r['cycles_per_s']:,.1f} | {r['lift_rel_error']:.1e} "
            f"| {r['thrust_rel_error']:.1e} | {r['stroke_power_rel_error']:.1e} |"
        )
    # Rust against NumPy at equal batch and substeps.
    numpy = {(r["batch"], r["substeps"]): r["cycles_per_s"] for r in pick(rows, "numpy")}
    pairs = []
    for (batch, substeps), rate in sorted(numpy.items()):
        one = pick(rows, "rust-core", threads=1, batch=batch, substeps=substeps)
        many = pick(rows, "rust-core", threads=cores, batch=batch, substeps=substeps)
        pairs.append(
            f"| {batch} | {substeps} | "
            + (f"{one[0]['cycles_per_s'] / rate:,.1f}x" if one else "-")
            + " | "
            + (f"{many[0]['cycles_per_s'] / rate:,.1f}x" if many else "-")
            + " |"
        )
    if pairs:
        lines += [
            "",
            f"| batch | substeps | Rust, 1 thread / NumPy | Rust, {cores} threads / NumPy |",
            "|---:|---:|---:|---:|",
            *pairs,
        ]
    lines += ["", *targets(rows, cores), "", *bindings(rows, cores), "", *ceiling(rows, peak, cores, default)]
    return "\n".join(lines) + "\n"


def targets(rows: list[dict[str, Any]], cores: int) -> list[str]:
    """The throughput targets for the core, checked against the rows: issue 5's three and
    the throughput issue's accurate rate."""
    out = ["| target | measured | met |", "|---|---|---|"]
    at_batch = [
        r
        for r in pick(rows, "rust-core", threads=cores, batch=TARGET_BATCH)
        if max(r["lift_rel_error"], r["thrust_rel_error"]) < ERROR_CEILING
    ]
    if at_batch:
        best = max(at_batch, key=lambda r: r["cycles_per_s"])
        err = max(best["lift_rel_error"], best["thrust_rel_error"])
        out.append(
            f"| ≥ {TARGET_CYCLES_PER_S:,.0f} cycles/s at batch {TARGET_BATCH} on {cores} cores, stroke-averaged error < {ERROR_CEILING:.0e} "
            f"| {best['cycles_per_s']:,.0f} at {best['substeps']} substeps (error {err:.1e}) | {_yes(best['cycles_per_s'] >= TARGET_CYCLES_PER_S)} |"
        )
        ratio = pick(rows, "numpy", batch=TARGET_BATCH, substeps=best["substeps"])
        if ratio:
            x = best["cycles_per_s"] / ratio[0]["cycles_per_s"]
            out.append(
                f"| ≥ {TARGET_NUMPY_RATIO:.0f}x NumPy at the same batch and substeps "
                f"| {x:,.1f}x at batch {TARGET_BATCH}, {best['substeps']} substeps | {_yes(x >= TARGET_NUMPY_RATIO)} |"
            )
    accurate = [
        r
        for r in pick(rows, "rust-core", threads=cores, batch=TARGET_BATCH)
        if max(r["lift_rel_error"], r["thrust_rel_error"], r["stroke_power_rel_error"]) <= ACCURATE_ERROR
    ]
    if accurate:
        best = max(accurate, key=lambda r: r["cycles_per_s"])
        out.append(
            f"| ≥ {TARGET_ACCURATE_CYCLES_PER_S:,.0f} cycles/s at batch {TARGET_BATCH} on {cores} cores, lift, thrust and stroke-power "
            f"errors all ≤ {ACCURATE_ERROR:.0e} | {best['cycles_per_s']:,.0f} at {best['substeps']} substeps "
            f"| {_yes(best['cycles_per_s'] >= TARGET_ACCURATE_CYCLES_PER_S)} |"
        )
    single = pick(rows, "python-vec", batch=1)
    if single:
        us = 1e6 / single[0]["cycles_per_s"]
        out.append(
            f"| < {TARGET_PYTHON_US:.0f} µs per cycle at batch 1 through Python "
            f"| {us:,.1f} µs at {single[0]['substeps']} substeps | {_yes(us < TARGET_PYTHON_US)} |"
        )
    return out


#: The targets of the throughput issue for the bindings and the other configurations.
TARGET_BINDING_OVERHEAD = 0.15
TARGET_BINDING_US_AT_1 = 30.0
TARGET_CONFIG_RATIO = 1.5
#: Randomised vehicles stay on the lane path (issue 31): within this of the default.
TARGET_RANDOMIZED_RATIO = 1.2


def bindings(rows: list[dict[str, Any]], cores: int) -> list[str]:
    """What a step costs through each Python path against the core alone (µs per call and
    per vehicle-cycle), and the targets for the bindings and the other configurations."""
    out = [
        "| batch | core, µs per call | make_vec, µs per call | SB3 adapter, µs per call | make_vec over the core | SB3 over the core |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    core = {r["batch"]: r for r in pick(rows, "rust-core", threads=cores) if r["substeps"] == rows[0]["substeps"]}
    vec = {r["batch"]: r for r in pick(rows, "python-vec")}
    sb3 = {r["batch"]: r for r in pick(rows, "python-sb3")}

    def per_call(r: dict[str, Any] | None) -> str:
        return f"{r['batch'] * 1e6 / r['cycles_per_s']:,.1f}" if r else "-"

    def over(r: dict[str, Any] | None, c: dict[str, Any]) -> str:
        return f"{c['cycles_per_s'] / r['cycles_per_s'] - 1:+.0%}" if r else "-"

    for batch in sorted(vec):
        c = core.get(batch)
        if c is None:
            continue
        out.append(
            f"| {batch} | {per_call(c)} | {per_call(vec[batch])} | {per_call(sb3.get(batch))} "
            f"| {over(vec[batch], c)} | {over(sb3.get(batch), c)} |"
        )
    out += ["", "| target | measured | met |", "|---|---|---|"]
    for name, table in (("make_vec", vec), ("the SB3 adapter", sb3)):
        worst = [
            (b, core[b]["cycles_per_s"] / table[b]["cycles_per_s"] - 1) for b in sorted(table) if b >= 16 and b in core
        ]
        if worst:
            b, x = max(worst, key=lambda w: w[1])
            out.append(
                f"| {name} within {TARGET_BINDING_OVERHEAD:.0%} of the core per vehicle-cycle at batch ≥ 16 "
                f"| worst {x:+.0%} (batch {b}) | {_yes(x <= TARGET_BINDING_OVERHEAD)} |"
            )
        if 1 in table:
            us = 1e6 / table[1]["cycles_per_s"]
            out.append(
                f"| {name} under {TARGET_BINDING_US_AT_1:.0f} µs per call at batch 1 | {us:,.1f} µs | {_yes(us < TARGET_BINDING_US_AT_1)} |"
            )
    for impl, what, target in (
        ("python-vec-scfm", "SCFM actuation, per-vehicle commands", TARGET_CONFIG_RATIO),
        ("python-vec-relative", "relative airflow", TARGET_CONFIG_RATIO),
        ("python-vec-randomized", "randomised vehicles (domain randomisation)", TARGET_RANDOMIZED_RATIO),
    ):
        for r in pick(rows, impl, batch=256):
            base = pick(rows, "python-vec", batch=256)
            if base:
                x = base[0]["cycles_per_s"] / r["cycles_per_s"]
                out.append(
                    f"| {what} within {target}x of the default per vehicle-cycle at batch 256 "
                    f"| {x:,.2f}x | {_yes(x <= target)} |"
                )
    return out


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"


def ceiling(rows: list[dict[str, Any]], peak: dict[int, float], cores: int, default: int) -> list[str]:
    """What the stepper achieves against the CPU's measured FMA peak."""
    flop = _core.FLOP_PER_SUBSTEP
    out = [
        f"Cost per vehicle and substep (hand count of the lane kernel): {flop:,} floating-point operations, "
        f"{_core.SIN_COS_PER_SUBSTEP} sine-cosine pairs and {_core.EXP_PER_SUBSTEP} exponentials. "
        f"Measured FMA peak: {peak[1]:,.1f} GFLOP/s on 1 thread, {peak[cores]:,.1f} GFLOP/s on {cores}.",
        "",
        "| threads | batch | substeps | cycles/s | GFLOP/s | of the FMA peak | cycles/s at the peak |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in pick(rows, "rust-core"):
        if r["batch"] not in (1, TARGET_BATCH) and r["substeps"] == default:
            continue
        gflops = r["cycles_per_s"] * r["substeps"] * flop / 1e9
        top = peak[r["threads"]] * 1e9 / (r["substeps"] * flop)
        out.append(
            f"| {r['threads']} | {r['batch']} | {r['substeps']} | {r['cycles_per_s']:,.0f} | {gflops:,.1f} "
            f"| {gflops / peak[r['threads']]:.0%} | {top:,.0f} |"
        )
    return out
