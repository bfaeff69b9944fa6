"""flapmav_env.plots.coupling: the correlation surfaces as a PNG."""

from flapmav_env.plots.coupling import plot_surfaces


def test_the_surfaces_are_a_png(tmp_path):
    rows = [
        {
            "averaging": a,
            "f_k_hz": x,
            "f_psi_hz": y,
            "r_lift_ideal": 0.9,
            "r_lift_disturbance": 0.1,
            "r_thrust_ideal": 1.0,
            "r_thrust_disturbance": 0.0,
        }
        for a in ("cycle", "moving")
        for x in (1.0, 2.0)
        for y in (1.0, 2.0)
    ]
    assert plot_surfaces(rows, tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
