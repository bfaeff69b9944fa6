"""The picture of the throughput benchmark (``flapmav bench-throughput``): ``throughput.png``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..benchmark.throughput import TARGET_BATCH, TARGET_CYCLES_PER_S, pick
from . import pyplot


def plot_throughput(rows: list[dict[str, Any]], default: int, path: Path) -> Path:
    """Cycles per second against batch size (default substeps); against substeps at
    TARGET_BATCH with the error of each setting; and against the error itself (the cost of
    accuracy: the largest of the lift, thrust and stroke-power errors)."""
    plt = pyplot()
    cores = max(r["threads"] for r in rows)
    fig, (left, right, cost) = plt.subplots(1, 3, figsize=(17, 4.5), constrained_layout=True)
    series = [
        ("rust-core", 1, "Rust core, 1 thread"),
        ("rust-core", cores, f"Rust core, {cores} threads"),
        ("python-vec", cores, "gymnasium make_vec(...).step"),
        ("numpy", 1, "NumPy, vectorised"),
    ]
    for impl, threads, label in series:
        pts = sorted((r["batch"], r["cycles_per_s"]) for r in pick(rows, impl, threads=threads, substeps=default))
        if pts:
            left.plot(*zip(*pts), "o-", label=label)
    left.set(
        xscale="log",
        yscale="log",
        xlabel="batch (vehicles)",
        ylabel="stroke cycles per second",
        title=f"{default} substeps per cycle",
    )
    left.axhline(TARGET_CYCLES_PER_S, color="k", ls=":", lw=1, label=f"{TARGET_CYCLES_PER_S:,.0f} cycles/s")
    left.legend(fontsize=8)
    left.grid(True, which="both", alpha=0.3)
    for impl, label in (("rust-core", f"Rust core, {cores} threads"), ("numpy", "NumPy")):
        pts = sorted(
            (r["substeps"], r["cycles_per_s"])
            for r in pick(rows, impl, batch=TARGET_BATCH)
            if impl == "numpy" or r["threads"] == cores
        )
        if pts:
            right.plot(*zip(*pts), "o-", label=label)
    right.set(
        yscale="log", xlabel="substeps per cycle", ylabel="stroke cycles per second", title=f"batch {TARGET_BATCH}"
    )
    right.grid(True, which="both", alpha=0.3)
    err = sorted(
        {(r["substeps"], max(r["lift_rel_error"], r["thrust_rel_error"]), r["stroke_power_rel_error"]) for r in rows}
    )
    twin = right.twinx()
    twin.plot([e[0] for e in err], [e[1] for e in err], "k--", lw=1, label="lift/thrust error")
    twin.plot([e[0] for e in err], [e[2] for e in err], "k:", lw=1, label="stroke power error")
    twin.set(yscale="log", ylabel="relative error")
    lines = right.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    right.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8)
    core = sorted(
        (max(r["lift_rel_error"], r["thrust_rel_error"], r["stroke_power_rel_error"]), r["cycles_per_s"], r["substeps"])
        for r in pick(rows, "rust-core", threads=cores, batch=TARGET_BATCH)
    )
    if core:
        cost.plot(
            [c[0] for c in core], [c[1] for c in core], "o-", label=f"Rust core, {cores} threads, batch {TARGET_BATCH}"
        )
        for e, rate, n in core:
            cost.annotate(f"{n}", (e, rate), textcoords="offset points", xytext=(4, 4), fontsize=7)
    cost.axvline(1e-5, color="k", ls=":", lw=1, label="1e-5")
    cost.set(
        xscale="log",
        yscale="log",
        xlabel="largest stroke-averaged error (lift, thrust, stroke power)",
        ylabel="stroke cycles per second",
        title="the cost of accuracy (labels: substeps)",
    )
    cost.grid(True, which="both", alpha=0.3)
    cost.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
