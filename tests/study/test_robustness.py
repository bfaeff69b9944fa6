"""flapmav_env.study.robustness: the grid, its points as the environment flies them, and the
tables, on short runs of the baselines (a learned group is stood in for by MIM at two
"training seeds": the tables treat it as one)."""

import dataclasses
import math
import re
from pathlib import Path

import pytest

import flapmav_env as fm
from flapmav_env import _core
from flapmav_env.envs import FlapMavVectorEnv
from flapmav_env.study import robustness as rb
from flapmav_env.study.evaluation import Agent, baseline_agent, score
from flapmav_env.study.tables import write_csv

SEEDS = [1000, 1001, 1002]
ROOT = Path(__file__).resolve().parents[2]
GROUP = ROOT / "training" / "policies" / "study" / "mim_w2"


def _point(error: str, value: float | None = None) -> rb.Point:
    return next(p for p in rb.points() if p.error == error and p.value == value)


def test_the_grid_is_one_table_and_every_point_is_accepted_by_the_core():
    assert [e.name for e in rb.ERRORS] == [
        "mass",
        "spring",
        "pitch_damping",
        "obs_delay",
        "action_delay",
        "position_noise",
    ]
    by = {e.name: e for e in rb.ERRORS}
    assert by["mass"].values == by["spring"].values == (0.8, 0.9, 1.1, 1.2)
    assert by["obs_delay"].values == (1, 2) and by["action_delay"].values == (1,)
    assert [e.nominal for e in rb.ERRORS] == [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    # One step is one stroke cycle: 40 ms at the nominal 25 Hz, from the core's defaults.
    assert rb.STEP_MS == pytest.approx(1e3 / (_core.Params().stroke_omega / (2 * math.pi)))
    assert rb.STEP_MS == pytest.approx(40.0)
    assert by["obs_delay"].text(2) == "2 steps (80 ms)" and by["obs_delay"].short(2) == "obs delay 80 ms"
    assert by["position_noise"].settings(0.02) == {"noise_position_m": 0.02, "noise_velocity_mps": pytest.approx(0.05)}
    rb.check(rb.ERRORS, rb.JOINT)  # the core knows every field and accepts every value
    grid = rb.points()
    assert grid[0].error == rb.NOMINAL and grid[-1].error == rb.JOINT_NAME
    assert len(grid) == 2 + sum(len(e.values) for e in rb.ERRORS)
    assert [p for p in grid if p.error == rb.NOMINAL] == [grid[0]]  # one nominal point, shared


def test_the_nominal_point_is_the_evaluations_score_bit_for_bit():
    for agent in (baseline_agent("mim"), baseline_agent("scfm")):
        row = rb.score_at(agent, rb.points()[0], "Hover", SEEDS)
        assert {k: v for k, v in row.items() if k not in ("error", "value", "setting", "label")} == score(
            agent, "Hover", SEEDS
        )


@pytest.mark.skipif(not (GROUP / "seed0" / "model.zip").exists(), reason="the study's policies are not here")
def test_a_learned_policy_is_scored_as_the_evaluation_scores_it_and_flies_the_error():
    pytest.importorskip("stable_baselines3")
    (agent,) = rb.load_agents([GROUP / "seed0"], progress=False)[3:]
    assert agent.name == "PPO-MIM w2" and agent.training_seed == 0
    nominal = rb.score_at(agent, rb.points()[0], "Hover", SEEDS[:2])
    assert {k: nominal[k] for k in ("energy_per_seed_J", "rms_per_seed_m")} == {
        k: v for k, v in score(agent, "Hover", SEEDS[:2]).items() if k in ("energy_per_seed_J", "rms_per_seed_m")
    }
    late = rb.score_at(agent, _point("obs_delay", 2), "Hover", SEEDS[:2])
    assert late["rms_per_seed_m"] != nominal["rms_per_seed_m"]


def test_a_params_error_is_a_fixed_draw_about_the_agents_own_vehicle():
    mass = rb.ERRORS[0]
    assert mass.kwargs(1.2, {"actuation": "scfm"}) == {"actuation": "scfm", "randomize": {"m_body": [1.2, 1.2]}}
    own = {"params": {"m_body": 5e-3, "u0": 0.004}, "randomize": {"b_v": 0.3}, "gains": {"steer": {"mim_roll_dk": 5.0}}}
    moved = mass.kwargs(0.8, own)
    assert moved == {**own, "randomize": {"b_v": 0.3, "m_body": [0.8, 0.8]}}
    assert own["randomize"] == {"b_v": 0.3}  # the agent's own settings are not touched
    assert rb.ERRORS[3].kwargs(2, own) == {**own, "obs_delay_steps": 2}
    # The vehicle flown: the agent's own mass times the factor, every episode.
    env = FlapMavVectorEnv("Hover", 2, params={"m_body": 5e-3}, **mass.kwargs(0.8))
    env.reset(seed=[1, 2])
    assert [env.model(i)["m_body"] for i in range(2)] == [pytest.approx(4e-3)] * 2
    env.close()


def test_a_heavier_body_costs_scfm_more_and_mim_less_so_mims_saving_grows():
    # Neither knows the extra weight: SCFM's lift loop raises the stroke frequency (more power);
    # MIM's softens the spring, and in this model more lift at the same stroke comes from a
    # softer spring (more pitch, less drag), at less stroke power.
    runs = [
        rb.score_at(baseline_agent(c), pt, "Hover", SEEDS)
        for pt in (rb.points()[0], _point("mass", 1.2))
        for c in ("mim", "scfm")
    ]
    mim, scfm, heavy_mim, heavy_scfm = runs
    assert heavy_mim["energy_J"] < mim["energy_J"] and heavy_scfm["energy_J"] > 1.1 * scfm["energy_J"]
    assert all(r["lost_control_rate"] == 0 for r in runs)
    nominal, heavy = rb.savings(runs)
    assert heavy["saving"] > nominal["saving"] + 0.1 and heavy["compared"] == len(SEEDS)
    p = _core.Params()
    assert fm.stroke_average(fm.trim(p).k_op * 0.8).stroke_power_W < fm.stroke_average(fm.trim(p).k_op).stroke_power_W


def test_a_two_step_delay_changes_what_mim_flies():
    mim = baseline_agent("mim")
    nominal = rb.score_at(mim, rb.points()[0], "Hover", SEEDS)
    late = rb.score_at(mim, _point("obs_delay", 2), "Hover", SEEDS)
    lagging = rb.score_at(mim, _point("action_delay", 1), "Hover", SEEDS)
    assert late["rms_error_m"] > 3 * nominal["rms_error_m"]
    assert late["energy_per_seed_J"] != nominal["energy_per_seed_J"]
    assert lagging["rms_error_m"] > nominal["rms_error_m"]
    assert late["setting"] == "2 steps (80 ms)"


def test_the_spring_gain_is_an_error_the_controllers_do_not_know_unlike_a_params_vehicle():
    # An environment built on params with the gain re-trims for it (k_op / gain, every command
    # with it): that flies as the nominal one, and the rows flag it. The grid's point does not.
    p = _core.Params()
    assert fm.trim(p.replace(k_rot_gain=1.2)).k_op == pytest.approx(fm.trim(p).k_op / 1.2, rel=1e-9)
    retrimmed = rb.Point("retrimmed", 1.2, "params", "retrimmed", lambda kw: {**kw, "params": {"k_rot_gain": 1.2}})
    mim = baseline_agent("mim")
    grid = (rb.points()[0], retrimmed, _point("spring", 1.2))
    rows = rb.aggregate([rb.score_at(mim, pt, "Hover", SEEDS) for pt in grid])
    assert [r["as_nominal"] for r in rows] == [False, True, False]
    assert rows[2]["rms_error_m"] > 1.5 * rows[0]["rms_error_m"]


def test_the_joint_draws_give_each_seed_its_own_vehicle_whatever_its_neighbours():
    mim = baseline_agent("mim")
    joint = next(p for p in rb.points() if p.joint)
    both = rb.score_at(mim, joint, "Hover", [1000, 1001])
    alone = rb.score_at(mim, joint, "Hover", [1001])
    assert alone["energy_per_seed_J"] == both["energy_per_seed_J"][1:]
    nominal = rb.score_at(mim, rb.points()[0], "Hover", [1000, 1001])
    assert all(a != b for a, b in zip(both["energy_per_seed_J"], nominal["energy_per_seed_J"]))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"values": (-0.5,)}, "mass = -0.5 is outside the allowed range (0, inf) (times the nominal value)"),
        ({"values": (math.nan,)}, "mass = nan is outside the allowed range"),
        ({"values": (1.0, 1.2)}, "mass = 1 is the nominal point, which every grid shares"),
        ({"values": ()}, "mass: at least one value is needed"),
        ({"values": (1.1, 1.1)}, "mass: the values 1.1, 1.1 repeat"),
        ({"values": ("heavy",)}, "mass = 'heavy' is not a number"),
        ({"target": "vehicle"}, "mass: target = 'vehicle' is not one of 'params', 'env'"),
        (
            {"target": rb.ENV, "field": "obs_delay_steps", "unit": "steps", "values": (1.5,)},
            "mass = 1.5 is outside the allowed range whole numbers from 1 (steps)",
        ),
        ({"target": rb.ENV, "field": "noise_position_m", "unit": "m", "values": (-0.01,)}, "mass = -0.01 is outside"),
    ],
)
def test_a_bad_grid_value_is_refused_by_name(kwargs, message):
    base = {"name": "mass", "target": rb.PARAMS, "field": "m_body", "values": (0.9,), "unit": "×", "label": "m"}
    with pytest.raises(ValueError, match=re.escape(message)):
        rb.Error(**{**base, **kwargs})


def test_a_point_the_core_refuses_is_named_before_any_flight():
    high = rb.Error("height", rb.PARAMS, "h0", (100.0,), "×", "h0")
    with pytest.raises(
        ValueError,
        match=r"^height ×100: randomize\.h0 = \[100\.0, ?100\.0\] reaches h0 = 2\.8\d* m is outside the allowed range \[-1, 1\] m$",
    ):
        rb.check([high])
    gravity = rb.Error("gravity", rb.PARAMS, "g", (1.1,), "×", "g")
    with pytest.raises(ValueError, match='^gravity ×1.1: randomize names "g", which is not one of "rho"'):
        rb.check([gravity])
    unknown = rb.Error("wind", rb.ENV, "wind_mps", (1.0,), "m", "wind")
    with pytest.raises(ValueError, match="^wind wind_mps 1 m: .*wind_mps"):
        rb.check([unknown])
    late = rb.Error("late", rb.ENV, "obs_delay_steps", (5000,), "steps", "delay")
    with pytest.raises(
        ValueError, match=r"^late 5000 steps \(200000 ms\): obs_delay_steps = 5000(\.0)? steps .*\[0, 1000\]"
    ):
        rb.check([late])
    with pytest.raises(
        ValueError,
        match=r"^joint randomize m_body ±150%: randomize.m_body = 1\.5 is outside the allowed range \[0, 1\)",
    ):
        rb.check([], {"m_body": 1.5})
    with pytest.raises(ValueError, match="errors = wind is not among mass, spring"):
        rb.errors_named(["wind"])
    with pytest.raises(ValueError, match="tasks = Orbit is not among the maneuvers"):
        rb.study(tasks=["Orbit"], agents=[], progress=False)


def _run(agent, maneuver, energies, rms, lost, training_seed=None, error=rb.NOMINAL, value=None):
    n = len(energies)
    return {
        "error": error,
        "value": value,
        "setting": error if value is None else f"×{value:g}",
        "label": error if value is None else f"{error} ×{value:g}",
        "maneuver": maneuver,
        "agent": agent,
        "training_seed": training_seed,
        "seeds": n,
        "energy_per_seed_J": list(energies),
        "rms_per_seed_m": list(rms),
        "lost_per_seed": list(lost),
    }


def test_an_undefined_figure_says_lost_and_no_nan_reaches_a_table(tmp_path):
    runs = [
        _run("MIM", "Hover", [2.0, 2.2], [0.01, 0.02], [False, False]),
        _run("SCFM", "Hover", [1.0, 2.0], [0.01, 0.03], [True, False]),
        _run("PPO-MIM w2", "Hover", [0.5, 0.6], [0.2, 0.3], [True, True], training_seed=0),
        _run("PPO-MIM w2", "Hover", [0.5, 0.6], [0.2, 0.3], [True, True], training_seed=1),
        _run("MIM", "Hover", [0.1], [0.5], [True], error="mass", value=1.2),
        _run("SCFM", "Hover", [2.1], [0.01], [False], error="mass", value=1.2),
    ]
    rows = rb.aggregate(runs)
    mim, scfm, ppo, heavy = rows[0], rows[1], rows[2], rows[3]
    assert mim["rms_error_m"] == pytest.approx(0.015) and mim["lost_control_rate"] == 0
    # Over the episodes that kept control only: SCFM's second episode.
    assert scfm["energy_J"] == 2.0 and scfm["rms_error_m"] == 0.03 and scfm["lost_control_rate"] == 0.5
    assert scfm["kept_control"] == 1 and scfm["mean_power_W"] == 2.0 / 1.0  # Hover lasts 1 s
    assert ppo["training_seeds"] == 2 and ppo["lost_control_rate"] == 1.0
    assert ppo["rms_error_m"] == ppo["energy_J"] == ppo["mean_power_W"] == ppo["rms_ci_low_m"] == rb.LOST
    assert heavy["rms_error_m"] == rb.LOST
    saving = rb.savings(runs)
    assert [(s["error"], s["compared"]) for s in saving] == [(rb.NOMINAL, 1), ("mass", 0)]
    assert saving[0]["saving"] == pytest.approx(1 - 2.2 / 2.0)  # over the seed both kept
    assert saving[1]["saving"] == rb.LOST
    summary = {r["agent"]: r for r in rb.summary(runs) if r["error"] == rb.NOMINAL}
    assert summary["PPO-MIM w2"]["rms_gmean_m"] == rb.LOST and summary["PPO-MIM w2"]["lost_on"] == "Hover"
    assert summary["SCFM"]["rms_gmean_m"] == pytest.approx(0.03) and summary["SCFM"]["lost_on"] == ""
    text = write_csv(tmp_path / "r.csv", rows, rb.COLUMNS).read_text()
    write_csv(tmp_path / "s.csv", saving, rb.SAVING_COLUMNS)
    write_csv(tmp_path / "m.csv", list(summary.values()), rb.SUMMARY_COLUMNS)
    assert "nan" not in text.lower() and ",lost," in text


def test_over_the_maneuvers_is_a_geometric_mean_with_its_interval_over_the_right_units():
    runs = []
    for m, scale in (("Hover", 1.0), ("Square", 4.0)):
        runs.append(_run("MIM", m, [1.0 * scale, 3.0 * scale], [0.01 * scale, 0.02 * scale], [False, False]))
        for s, x in ((0, 1.0), (1, 2.0)):
            runs.append(_run("PPO-MIM w2", m, [x * scale] * 2, [0.1 * x * scale] * 2, [False, False], training_seed=s))
    summary = {r["agent"]: r for r in rb.summary(runs)}
    mim, ppo = summary["MIM"], summary["PPO-MIM w2"]
    # Each seed's (or policy's) geometric mean over the maneuvers, then their mean.
    assert mim["rms_gmean_m"] == pytest.approx((0.01 * 2 + 0.02 * 2) / 2)
    assert ppo["rms_gmean_m"] == pytest.approx((0.1 * 2 + 0.2 * 2) / 2) and ppo["training_seeds"] == 2
    assert ppo["rms_ci_low_m"] == pytest.approx(0.2) and ppo["rms_ci_high_m"] == pytest.approx(0.4)
    assert mim["maneuvers"] == 2


def test_a_small_study_fills_every_table_and_its_markdown():
    mim, scfm = baseline_agent("mim"), baseline_agent("scfm")
    learned = [dataclasses.replace(mim, name="PPO-MIM w2", training_seed=s) for s in (0, 1)]
    agents: list[Agent] = [mim, scfm, *learned]
    result = rb.study(
        tasks=("Hover",),
        seeds=[1000, 1001],
        joint_seeds=[1000, 1001],
        errors=rb.errors_named(["obs_delay"]),
        agents=agents,
        progress=False,
    )
    assert len(result.runs) == 4 * len(agents)  # nominal, two delays, the joint draws
    assert [(r["agent"], r["error"], r["value"]) for r in result.rows[:4]] == [
        ("MIM", rb.NOMINAL, None),
        ("SCFM", rb.NOMINAL, None),
        ("PPO-MIM w2", rb.NOMINAL, None),
        ("MIM", "obs_delay", 1),
    ]
    ppo = result.rows[2]
    assert ppo["training_seeds"] == 2 and ppo["rms_ci_low_m"] == ppo["rms_ci_high_m"] == result.rows[0]["rms_error_m"]
    for r in result.rows:
        assert all(not (isinstance(v, float) and not math.isfinite(v)) for v in r.values()), r
    assert [s["error"] for s in result.savings] == [rb.NOMINAL, "obs_delay", "obs_delay", rb.JOINT_NAME]
    text = rb.markdown(result)
    assert "## Hover: RMS tracking error (cm)" in text and "| obs delay 80 ms |" in text
    assert "## The energy saving of MIM over SCFM" in text and "| joint draws |" in text
    assert "nan" not in text.lower()
