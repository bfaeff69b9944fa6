"""flapmav_env.plots.drift: the drift against bearing as a PNG."""

from flapmav_env.plots.drift import plot_drift


def test_the_drift_plot_is_a_png(tmp_path):
    rows = [
        {
            "vehicle": v,
            "controller": c,
            "side": s,
            "distance_m": d,
            "bearing_deg": b,
            "drift_m": 1.0 + b / 90,
            "lost_control": b == 135.0,
        }
        for v in ("nominal", "moved-com")
        for c in ("mim", "scfm")
        for s in ("left", "right")
        for d in (1.0, 2.0)
        for b in (45.0, 90.0, 135.0)
    ]
    assert plot_drift(rows, tmp_path / "d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
