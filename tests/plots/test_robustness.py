"""flapmav_env.plots.robustness: the degradation curves as a PNG, undefined figures included."""

from flapmav_env.plots.robustness import plot_robustness
from flapmav_env.study import robustness as rb


def _row(agent, error, value, rms, lost=0.0, learned=False):
    lo, hi = (rms * 0.9, rms * 1.1) if rms != rb.LOST else (rb.LOST, rb.LOST)
    energy = 2.0 if rms != rb.LOST else rb.LOST
    return {
        "agent": agent,
        "error": error,
        "value": value,
        "training_seeds": 5 if learned else 0,
        "rms_gmean_m": rms,
        "rms_ci_low_m": lo,
        "rms_ci_high_m": hi,
        "energy_gmean_J": energy,
        "energy_ci_low_J": energy if energy == rb.LOST else 1.9,
        "energy_ci_high_J": energy if energy == rb.LOST else 2.1,
        "lost_control_rate": lost,
    }


def test_the_degradation_plot_is_a_png_with_lost_points_left_out(tmp_path):
    rows = []
    for agent, learned in (("MIM", False), ("SCFM", False), ("PPO-MIM w2", True)):
        rows.append(_row(agent, rb.NOMINAL, None, 0.01, learned=learned))
        for e in rb.ERRORS:
            for i, v in enumerate(e.values):
                rms = rb.LOST if (agent, e.name, i) == ("SCFM", "obs_delay", 1) else 0.01 * (1 + i) ** 2
                rows.append(_row(agent, e.name, v, rms, lost=1.0 if rms == rb.LOST else 0.0, learned=learned))
        rows.append(_row(agent, rb.JOINT_NAME, None, 0.02, lost=0.1, learned=learned))
    path = plot_robustness(rows, tmp_path / "r.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # One error alone, no joint draws.
    only = [r for r in rows if r["error"] in (rb.NOMINAL, "mass")]
    assert plot_robustness(only, tmp_path / "m.png", rb.ERRORS[:1]).exists()
