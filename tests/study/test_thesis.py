"""The thesis comparison (flapmav_env.study.thesis): the figures file is read, the model's values
are computed under the stated conditions, and nothing is made up for an unknown figure."""

import math
from pathlib import Path

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.study import thesis
from flapmav_env.study.thesis import compare, hover_regime, markdown, phase_powers, read_figures
from tests.published import assert_reproduces, physics

ROOT = Path(__file__).resolve().parents[2]

FIGURES = """\
# Figures

| id | figure | conditions | thesis value | where |
|---|---|---|---|---|
| lift_kstar | mean lift per wing | k_rot = 1.5e-3 | 0.7 bw | §5.2 |
| kstar | k_rot of the largest lift | psi0 = 0 | about 1.5e-3 N·m/rad | §5.2 |
| thrust_psi15 | thrust | psi0 = -+15 deg | ±0.2 bw | §5.3 |
| loop | a figure the model does not know | | 3 W | §9 |
"""


def write(tmp_path, text=FIGURES):
    path = tmp_path / "figures.md"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_file_is_read_with_values_units_and_approximations(tmp_path):
    figures = read_figures(write(tmp_path))
    assert [f.id for f in figures] == ["lift_kstar", "kstar", "thrust_psi15", "loop"]
    assert (figures[1].value, figures[1].unit, figures[1].approximate) == (1.5e-3, "N·m/rad", True)
    assert (figures[2].value, figures[2].unit, figures[2].approximate) == (0.2, "bw", False)


def test_the_model_is_computed_and_an_unknown_figure_is_not(tmp_path):
    rows = compare(read_figures(write(tmp_path)))
    by = {r["id"]: r for r in rows}
    w = fm.Params().weight_N
    assert by["lift_kstar"]["model"] == fm.stroke_average(1.5e-3).lift_N / w
    assert by["lift_kstar"]["difference_pct"] == pytest.approx(100 * (by["lift_kstar"]["model"] / 0.7 - 1))
    assert by["kstar"]["model"] == fm.trim().k_peak and by["kstar"]["note"]
    assert by["thrust_psi15"]["model"] == pytest.approx(
        -fm.stroke_average(fm.trim().k_op, math.radians(15)).thrust_N / w
    )
    assert by["loop"]["model"] is None and by["loop"]["difference_pct"] is None and "not computed" in by["loop"]["note"]
    assert "not computed" in markdown(rows, hover_regime())


def test_a_unit_the_model_does_not_give_or_a_malformed_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="the model computes 'bw'"):
        compare(read_figures(write(tmp_path, FIGURES.replace("0.7 bw", "0.7 N"))))
    with pytest.raises(ValueError, match="holds no table"):
        read_figures(write(tmp_path, "# nothing\n"))
    with pytest.raises(ValueError, match="does not start with a number"):
        read_figures(write(tmp_path, FIGURES.replace("3 W", "large")))


def test_the_hover_regime_is_measured_and_consistent():
    r = hover_regime()
    a = fm.stroke_average(fm.trim().k_op)
    assert r["pitch_amplitude_deg"] == pytest.approx(math.degrees(a.pitch_max))
    assert r["alpha_min_deg"] < r["alpha_max_deg"] <= 90 + r["pitch_amplitude_deg"]
    assert r["stroke_power_W"] == 2 * a.stroke_power_W
    assert 0 < r["figure_of_merit"] < 1
    # The actuator disk: W^1.5 / sqrt(2 rho A), A = 2 A0 R^2 (both wings' sectors).
    p = fm.Params()
    assert r["ideal_power_W"] == pytest.approx(
        p.weight_N**1.5 / math.sqrt(4 * p.rho * p.stroke_amplitude * p.wing_span**2)
    )


def test_the_committed_comparison_is_what_the_code_computes():
    committed = ROOT / "training" / "results" / "thesis" / "thesis_comparison.md"
    assert_reproduces(markdown(compare(read_figures()), hover_regime(), phase_powers()), committed, physics)


def test_the_committed_psi20_readings_are_what_the_code_computes():
    committed = ROOT / "training" / "results" / "thesis" / "psi20_readings.md"
    figures = read_figures()
    made = thesis.psi20_markdown(thesis.psi20_readings(figures), figures, thesis.thrust_swing())
    assert_reproduces(made, committed, physics)


def test_the_psi20_figures_are_computed_at_k_star_with_the_thrust_forward():
    by = {r["id"]: r for r in compare(read_figures())}
    w = fm.Params().weight_N
    assert by["lift_psi20"]["model"] == fm.stroke_average(1.5e-3, math.radians(20)).lift_N / w
    assert by["thrust_psi20"]["model"] == fm.stroke_average(1.5e-3, math.radians(-20)).thrust_N / w > 0


def test_each_psi20_reading_is_mirror_symmetric_and_has_no_nan():
    figures = read_figures()
    rows = thesis.psi20_readings(figures)
    assert len(rows) == len({r["reading"] for r in rows}) >= 8
    for r in rows:
        values = [r[k] for k in thesis.PSI20_COLUMNS[1:-1]]
        assert all(math.isfinite(v) for v in values), r["reading"]
        if "from rest" in r["reading"]:
            # The first cycle from rest starts at the front of the stroke, at psi = psi0: no mirror.
            assert r["lift_plus_bw"] != r["lift_minus_bw"]
            continue
        # Hover airflow: lift even in psi0, thrust odd (MODEL.md §2.2, §2.3); 1e-6, as without
        # damping (b_psi = 0) only the rotational force damps the start transient: they differ by 2e-7.
        assert r["lift_plus_bw"] == pytest.approx(r["lift_minus_bw"], rel=1e-6), r["reading"]
        assert r["thrust_plus_bw"] == pytest.approx(-r["thrust_minus_bw"], rel=1e-6), r["reading"]
        assert r["thrust_minus_bw"] > 0
    by = {r["reading"].split(":")[0]: r for r in rows}
    # The filter passes a held command unchanged: its mean is the model's cycle.
    base = rows[0]
    assert by["the mean of six cycles through the impedance filter"]["thrust_minus_bw"] == pytest.approx(
        base["thrust_minus_bw"], rel=1e-12
    )
    # The rescaled psi0 gives the thesis's thrust by construction; matching means both within MATCH_RTOL.
    rescaled = rows[-1]
    assert rescaled["thrust_difference_pct"] == pytest.approx(0, abs=1e-6)
    for r in rows:
        assert r["matches"] == (
            abs(r["lift_difference_pct"]) <= 100 * thesis.MATCH_RTOL
            and abs(r["thrust_difference_pct"]) <= 100 * thesis.MATCH_RTOL
        )


def test_psi0_of_thrust_inverts_the_thrust_and_refuses_what_is_out_of_reach():
    w = fm.Params().weight_N
    psi0 = thesis.psi0_of_thrust(0.2)
    assert fm.stroke_average(1.5e-3, psi0).thrust_N / w == pytest.approx(0.2, rel=1e-9)
    with pytest.raises(ValueError, match="thrust_bw = 5"):
        thesis.psi0_of_thrust(5.0)


def test_the_readings_need_the_fig_5_4_figures(tmp_path):
    with pytest.raises(ValueError, match="lacks"):
        thesis.psi20_readings(read_figures(write(tmp_path)))


def _history_flight(maneuver, duration_s, power_W):
    from flapmav_env.study.flight import Flight

    t = np.arange(0.0, duration_s + 1e-9, 0.04)
    summary = {"duration_s": duration_s, "energy_pitch_J": power_W * duration_s, "lost_control": False}
    return Flight("scfm", maneuver, summary, {"t_s": t, "energy_pitch_J": power_W * t})


def test_the_active_pitch_parts_come_from_the_reference():
    assert thesis.active_pitch_part(_history_flight("hover", 1.0, 0.1)) == (0.0, 1.0)
    start, end = thesis.active_pitch_part(_history_flight("takeoff-descent", 15.0, 0.1))
    assert (start, end) == pytest.approx((0.5, 4.5))  # the climb of the reference, as its phases give it
    start, end = thesis.active_pitch_part(_history_flight("forward", 25.0, 0.1))
    t = np.array([start - 0.01, start])
    ref, _ = fm._core.maneuver_reference("forward", t)
    assert ref["vx_mps"][0] < 0.999 * 10.0 <= ref["vx_mps"][1] and end == 25.0
    with pytest.raises(ValueError, match="maneuver = 'square'"):
        thesis.active_pitch_part(_history_flight("square", 10.0, 0.1))


def test_the_active_pitch_power_is_the_mean_over_the_part_by_hand():
    # E_psi spent at a steady 0.1 W, then at 0.3 W after 2 s: the climb (0.5-4.5 s) averages
    # (1.5 * 0.1 + 2.5 * 0.3) / 4 W.
    f = _history_flight("takeoff-descent", 15.0, 0.1)
    t = f.history["t_s"]
    f.history["energy_pitch_J"] = np.where(t < 2.0, 0.1 * t, 0.2 + 0.3 * (t - 2.0))
    f.summary["energy_pitch_J"] = float(f.history["energy_pitch_J"][-1])
    assert thesis.active_pitch_power(f) == pytest.approx((1.5 * 0.1 + 2.5 * 0.3) / 4.0)


def test_the_active_pitch_readings_put_e_psi_first_beside_the_thesis(tmp_path):
    rows = thesis.active_pitch_readings(read_figures(), None)
    assert [r["id"] for r in rows] == ["active_pitch_hover", "active_pitch_takeoff", "active_pitch_forward"]
    hover = rows[0]
    from flapmav_env.study.flight import fly

    f = fly("scfm", "hover")
    assert hover["spring_W"] == f.summary["energy_pitch_J"] / f.summary["duration_s"]
    assert all(math.isfinite(v) for r in rows for k, v in r.items() if k.endswith("_W"))
    text = thesis.active_pitch_markdown(rows, hover_regime())
    assert "times E_ψ's reading" in text and "nan" not in text.lower()


def test_the_committed_active_pitch_readings_are_what_the_code_computes():
    committed = ROOT / "training" / "results" / "thesis" / "active_pitch_readings.md"
    made = thesis.active_pitch_markdown(thesis.active_pitch_readings(read_figures()), hover_regime())
    assert_reproduces(made, committed, physics)
