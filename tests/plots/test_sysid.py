"""flapmav_env.plots.sysid: the Bode plots as a PNG."""

import flapmav_env as fm
from flapmav_env.plots.sysid import plot_bode
from flapmav_env.study import sysid


def test_the_bode_plots_are_a_png(tmp_path):
    setup = sysid.SysidSetup(period_cycles=128, periods=2, lines=4, f_min_hz=1.0)
    lines, models = sysid.identify(setup, fm.Params(), filters=(True,))
    assert plot_bode(lines, models, tmp_path / "b.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
