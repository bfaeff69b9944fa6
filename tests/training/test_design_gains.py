"""training/design_gains.py: the committed gains (rust/flapmav-core/config/flight.toml) are its design."""

import subprocess
import sys
from pathlib import Path

import pytest


def test_the_committed_gains_are_what_the_design_script_writes():
    pytest.importorskip("control")
    script = Path(__file__).resolve().parents[2] / "training" / "design_gains.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_lqr_from_identified_models_is_today_s_for_the_same_plant(tmp_path):
    """An identified model that is exactly today's plant (the static slope through the 10 Hz
    filter, no rate term) gives today's gains; the comparison names both."""
    pytest.importorskip("control")
    import csv
    import math

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "training"))
    import design_gains

    import flapmav_env as fm

    params = fm.Params()
    s = design_gains.slopes(params)
    tau = 1 / (2 * math.pi * params.impedance_filter_hz)
    models = tmp_path / "m.csv"
    with models.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["filter", "channel", "gain_bw", "rate_gain_bw_s", "tau_s"])
        for channel, slope in (("G_ZK", s["lift_per_dK"]), ("G_XPsi", s["thrust_per_psi0"])):
            w.writerow(["on", channel, slope / (2 * params.weight_N), 0.0, tau])
    today = design_gains.design(params, 0.02, 0.15, 0.25)
    ident = design_gains.identified(models, params)
    q = design_gains.np.diag([1 / 0.02**2, 1 / 0.15**2])
    r_force = 1 / (0.25 * params.weight_N) ** 2
    period = 2 * math.pi / params.stroke_omega
    for name in ("mim.lift", "mim.thrust"):
        k, k_rate, t = ident[name]
        gain = design_gains.lqr_gain_identified(k, k_rate, t, params.m_body, period, q, r_force)
        assert gain == pytest.approx(today[name], rel=1e-6)
    out = tmp_path / "c.md"
    assert design_gains.main(["--from-sysid", str(models), "--compare", str(out)]) == 0
    assert "| mim.lift | identified |" in out.read_text() and "| mim.thrust | static slopes |" in out.read_text()
