"""flapmav_env.plots.throughput: the throughput benchmark's rows as a PNG."""

from flapmav_env.plots.throughput import plot_throughput


def row(impl, threads, batch, substeps, rate, err):
    return {
        "implementation": impl,
        "threads": threads,
        "batch": batch,
        "substeps": substeps,
        "cycles_per_s": rate,
        "lift_rel_error": err,
        "thrust_rel_error": 2 * err,
        "stroke_power_rel_error": 10 * err,
    }


def test_plot_throughput_writes_a_png(tmp_path):
    rows = [row("rust-core", t, b, 160, 1e4 * t * b**0.3, 1e-7) for t in (1, 2) for b in (1, 16, 1024)]
    rows += [row("rust-core", 2, 1024, n, 2e7 / n, 1e-7 * (160 / n) ** 4) for n in (80, 120)]
    rows += [row("python-vec", 2, b, 160, 1e4 * b**0.2, 1e-7) for b in (1, 16)]
    rows += [row("numpy", 1, b, 160, 6 * b**0.7, 1e-7) for b in (1, 16, 1024)]
    path = plot_throughput(rows, 160, tmp_path / "throughput.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
