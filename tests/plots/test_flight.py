"""flapmav_env.plots.flight: the panels of one flight as a PNG."""

from flapmav_env.plots.flight import plot_flight
from flapmav_env.study.flight import fly

PNG = b"\x89PNG\r\n\x1a\n"


def test_plot_flight_writes_a_png_for_either_controller(tmp_path):
    for controller in ("mim", "scfm"):
        path = plot_flight(fly(controller, "hover", duration_s=1.0), tmp_path / "sub" / f"{controller}.png")
        assert path == tmp_path / "sub" / f"{controller}.png" and path.read_bytes()[:8] == PNG


def test_plot_flight_takes_a_string_path_and_marks_a_lost_control(tmp_path):
    from flapmav_env.study.flight import default_flight_config

    gains = default_flight_config()
    gains["limits"]["error_box_m"][0] = 0.01
    flight = fly("scfm", "forward", gains=gains)
    assert flight.lost_control
    path = plot_flight(flight, str(tmp_path / "lost.png"))
    assert path.read_bytes()[:8] == PNG
