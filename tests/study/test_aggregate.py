"""flapmav_env.study.aggregate: results over seeds with their intervals, the verdicts of the
Pareto table and the actuation comparison, on made-up rows."""

import pytest

from flapmav_env.study.aggregate import (
    COLUMNS,
    actuation_table,
    aggregate,
    markdown_table,
    pairs,
    pareto_table,
    verdict,
)


def row(maneuver, agent, seed, energy, rms, lost=0.0, per_seed=None):
    per_seed = per_seed or [energy]
    return {
        "maneuver": maneuver,
        "agent": agent,
        "training_seed": seed,
        "seeds": len(per_seed),
        "energy_J": energy,
        "mean_power_W": energy,
        "rms_error_m": rms,
        "max_error_m": 2 * rms,
        "lost_control_rate": lost,
        "energy_per_seed_J": per_seed,
        "rms_per_seed_m": [rms] * len(per_seed),
    }


def study():
    rows = []
    for m in ("Hover", "Forward"):
        rows.append(row(m, "MIM", None, 2.0, 0.010, per_seed=[1.99, 2.0, 2.01]))
        rows.append(row(m, "SCFM", None, 2.1, 0.003, per_seed=[2.09, 2.1, 2.11]))
        for s, d in enumerate((-0.01, 0.0, 0.01)):
            rows.append(row(m, "PPO-MIM w2", s, 1.9 + d, 0.005 + d / 10))
            rows.append(
                row(m, "PPO-SCFM w2", s, 2.0 + d, 0.004 + d / 10, lost=0.5 if m == "Forward" and s == 0 else 0.0)
            )
    return rows


def test_learned_agents_are_aggregated_over_training_seeds_and_baselines_over_evaluation_seeds():
    agg = aggregate(study())
    assert [(r["maneuver"], r["agent"]) for r in agg][:4] == [
        ("Hover", a) for a in ("MIM", "SCFM", "PPO-MIM w2", "PPO-SCFM w2")
    ]
    learned = agg[2]
    assert learned["training_seeds"] == 3 and learned["energy_J"] == pytest.approx(1.9)
    assert learned["max_error_m"] == pytest.approx(0.01), "the mean of the episodes' largest errors"
    assert learned["energy_ci_low_J"] < 1.9 < learned["energy_ci_high_J"] and learned["energy_iqm_J"] == pytest.approx(
        1.9
    )
    assert agg[0]["training_seeds"] == 0 and agg[0]["energy_ci_low_J"] < 2.0 < agg[0]["energy_ci_high_J"]
    assert set(COLUMNS) <= set(agg[0])
    assert agg[7]["lost_control_rate"] == pytest.approx(0.5 / 3)


def test_verdicts_compare_the_intervals():
    agg = aggregate(study())
    mim, scfm, learned = agg[0], agg[1], agg[2]
    assert verdict(learned, mim) == "dominates"
    assert verdict(mim, learned) == "is dominated"
    assert verdict(learned, scfm) == "trades: less energy, more error"
    assert verdict(learned, learned) == "within the CIs on both"
    assert verdict(agg[7], agg[4]).startswith("none: it lost control in 17%")


def test_the_tables_pair_learned_mim_with_learned_scfm_and_name_every_verdict():
    agg = aggregate(study())
    assert pairs(agg) == [("PPO-MIM w2", "PPO-SCFM w2")]
    table = markdown_table(agg)
    assert table.count("| Hover |") == 4 and "3 × 1" in table and "nan" not in table
    pareto = pareto_table(agg)
    assert "| Hover | PPO-MIM w2 |" in pareto and "against MIM | against SCFM" in pareto
    assert "- against MIM: dominates 2" in pareto
    act = actuation_table(agg)
    hover = next(line for line in act.splitlines() if line.startswith("| Hover"))
    assert "5.0% [" in hover and "4.8%" in hover  # 1 - 1.9 / 2.0; the hand-tuned 1 - 2.0 / 2.1
    forward = next(line for line in act.splitlines() if line.startswith("| Forward"))
    assert "none: lost control (SCFM 17%)" in forward
