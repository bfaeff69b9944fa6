"""flapmav_env.study.aggregate: results over seeds with their intervals, the verdicts of the
Pareto table and the actuation comparison, on made-up rows."""

import pytest

from flapmav_env.study.aggregate import (
    COLUMNS,
    KINDS,
    actuation_table,
    aggregate,
    best_table,
    kind,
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


def test_mim_roll_residuals_pair_with_scfm_residuals():
    rows = [
        row("Hover", "PPO-MIM+roll-residual w8 (RandomRegimes)", 0, 1.9, 0.005),
        row("Hover", "PPO-SCFM-residual w8 (RandomRegimes)", 0, 2.0, 0.004),
        row("Hover", "PPO-SCFM w8 (Hover)", 0, 2.0, 0.004),
    ]
    assert pairs(aggregate(rows)) == [
        ("PPO-MIM+roll-residual w8 (RandomRegimes)", "PPO-SCFM-residual w8 (RandomRegimes)")
    ]


def test_kinds_are_read_from_the_names():
    maneuvers = ("Hover", "Forward")
    assert [
        kind(n, maneuvers)
        for n in (
            "PPO-MIM w2",
            "PPO-MIM w8 (RandomRegimes)",
            "PPO-SCFM w8 (Forward)",
            "PPO-MIM+roll-residual w8 (RandomRegimes)",
            "PPO-SCFM-residual w8 (Hover)",
            "PPO-MIM w2 (RLlib)",
        )
    ] == [
        "generalist",
        "generalist, every regime",
        "specialist",
        "residual over MIM",
        "residual over SCFM",
        "generalist",
    ]
    assert set(KINDS) >= {kind(n, maneuvers) for n in ("PPO-MIM w2", "PPO-MIM-residual w2")}


def test_the_best_table_picks_per_kind_the_policy_that_dominates_most_and_counts_the_maneuvers():
    rows = study()
    for s, d in enumerate((-0.01, 0.0, 0.01)):
        # dominates both baselines on Hover (less energy than MIM, less error than SCFM)
        rows.append(row("Hover", "PPO-MIM-residual w8", s, 1.5 + d, 0.001 + d / 100))
        # on Forward: less error still, but it lost control once: never the best
        rows.append(row("Forward", "PPO-MIM-residual w8", s, 1.5 + d, 0.001, lost=0.2 if s == 1 else 0.0))
        rows.append(row("Forward", "PPO-MIM w8 (Forward)", s, 2.5 + d, 0.002 + d / 100))
    table = best_table(aggregate(rows))
    lines = table.splitlines()
    hover = [line for line in lines if line.startswith("| Hover |")]
    assert [line.split(" | ")[1:3] for line in hover] == [
        ["hand-tuned", "MIM"],
        ["hand-tuned", "SCFM"],
        ["generalist", "PPO-MIM w2"],  # it dominates MIM; PPO-SCFM w2, of less error, dominates none
        ["residual over MIM", "PPO-MIM-residual w8"],
    ]
    assert hover[-1].endswith("| dominates | dominates |")
    forward = [line.split(" | ")[1:3] for line in lines if line.startswith("| Forward |")]
    assert ["residual over MIM", "PPO-MIM-residual w8"] not in forward
    assert ["specialist", "PPO-MIM w8 (Forward)"] in forward
    assert "dominates every baseline on 1 of 2 maneuvers (Hover)." in table
