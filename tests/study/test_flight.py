"""Flights of the baseline controllers through the Python API (flapmav_env.study.flight): fly,
the flight's summary and history, fly_all and the benchmark table."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.envs.config import default_flight_config
from flapmav_env.study import flight
from flapmav_env.study.flight import (
    CSV_COLUMNS,
    TABLE_COLUMNS,
    Flight,
    fly,
    fly_all,
    markdown_table,
    table_rows,
)
from tests.published import assert_reproduces, physics


@pytest.mark.parametrize("controller", ["mim", "scfm"])
def test_hover_holds_position_within_millimetres(controller):
    f = fly(controller, "hover", duration_s=4.0)
    assert not f.lost_control
    assert f.summary["max_error_m"] < 6e-3
    assert f.summary["final_speed_mps"] < 1e-2


@pytest.mark.parametrize("controller", ["mim", "scfm"])
def test_equal_commands_keep_the_flight_mirror_symmetric(controller):
    h = fly(controller, "square").history
    for key in ("y_m", "vy_mps", "roll", "yaw", "rate_x", "rate_z"):
        assert np.abs(h[key]).max() < 1e-12, key
    assert np.array_equal(h["cmd_krot_r"], h["cmd_krot_l"]) and np.array_equal(h["cmd_split_r"], h["cmd_split_l"])


def test_energy_is_positive_and_grows_with_time():
    f = fly("mim", "square")
    e = f.history["energy_J"]
    assert e[0] == 0.0 and np.all(np.diff(e) > 0)
    # E_IM = E_stroke + the impedance term, which is tiny (MODEL.md §4: under 1 %) but there;
    # its three terms are checked in test_core_physics.
    impedance = f.summary["energy_J"] - f.summary["energy_stroke_J"]
    assert 0 < impedance < 0.01 * f.summary["energy_J"]
    assert np.all(np.diff(f.history["energy_impedance_J"]) >= 0) and f.history["energy_impedance_J"][-1] <= impedance
    # SCFM holds the impedance: its energy is E_stroke alone (MODEL.md §4).
    s = fly("scfm", "square").summary
    assert s["energy_J"] == s["energy_stroke_J"]


def test_mim_tracks_a_climb_by_softening_the_spring():
    h = fly("mim", "line").history
    climbing = (h["t_s"] > 1.2) & (h["t_s"] < 1.8)
    assert h["cmd_krot_r"][climbing].min() < fm.trim().k_op
    assert np.all(h["cmd_krot_r"] >= fm.Params().krot_min)
    assert np.abs(h["cmd_psi0_r"]).max() <= fm.Params().psi0_max + 1e-15


def test_scfm_commands_stay_within_their_limits():
    cfg = default_flight_config()["scfm"]
    h = fly("scfm", "takeoff-descent").history
    assert h["cmd_omega"].min() >= cfg["omega_min"] and h["cmd_omega"].max() <= cfg["omega_max"]
    assert h["cmd_split_r"].min() >= cfg["split_min"] and h["cmd_split_r"].max() <= cfg["split_max"]
    assert np.all(h["cmd_krot_r"] == fm.trim().k_op) and np.all(h["cmd_psi0_r"] == 0.0)


def test_relative_airflow_flies_too():
    f = fly("mim", "hover", params=fm.Params(airflow="relative"), duration_s=2.0)
    assert not f.lost_control and f.summary["max_error_m"] < 2e-2


def test_tight_limits_make_lost_control_data_not_a_crash():
    gains = default_flight_config()
    gains["limits"]["error_box_m"][0] = 0.01
    f = fly("scfm", "forward", gains=gains)
    r = f.report()
    assert r["lost_control"] and "flight box" in r["lost_control_reason"]
    assert all(math.isfinite(r[k]) for k in ("energy_J", "rms_error_m", "max_error_m", "final_speed_mps"))


def test_the_committed_benchmark_table_is_what_the_code_computes():
    committed = Path(__file__).resolve().parents[2] / "training" / "results" / "baselines" / "energy_per_maneuver.md"
    assert_reproduces(markdown_table(table_rows(fly_all(progress=False))), committed, physics)


def test_write_csv_holds_the_history_in_the_units_of_its_header(tmp_path):
    f = fly("mim", "hover", duration_s=1.0)
    path = f.write_csv(tmp_path / "sub" / "hover.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [c[0] for c in CSV_COLUMNS]
    assert len(rows) == len(f.history["t_s"]) == 25
    assert float(rows[-1]["pitch_deg"]) == pytest.approx(math.degrees(f.history["pitch"][-1]), rel=1e-8, abs=1e-12)


def test_fly_all_flies_maneuver_by_maneuver_mim_then_scfm():
    flights = fly_all(maneuvers=("hover", "line"), progress=False, workers=2)
    assert [(f.maneuver, f.controller) for f in flights] == [
        ("hover", "mim"),
        ("hover", "scfm"),
        ("line", "mim"),
        ("line", "scfm"),
    ]
    rows = table_rows(flights)
    assert all(tuple(r) == TABLE_COLUMNS for r in rows)
    assert rows[2]["energy_J"] == flights[2].report()["energy_J"] and rows[2]["lost_control"] is False


def test_the_history_is_the_cores_columns_and_the_docstring_tables_them():
    f = fly("scfm", "hover", duration_s=0.2)
    assert list(f.history) == list(flight.HISTORY_COLUMNS)
    assert flight.history_table() in flight.__doc__, "paste flight.history_table() into the module docstring"
    assert [c[0] for c in CSV_COLUMNS if c[1] == "cmd_krot_r"] == ["cmd_krot_r_Nm_per_rad"]
    assert [c[0] for c in CSV_COLUMNS if c[1] == "roll"] == ["roll_deg"]


def test_the_old_duration_argument_still_works_with_a_warning():
    with pytest.warns(DeprecationWarning, match="duration_s"):
        old = fly("mim", "hover", duration=0.2)
    assert old.summary == fly("mim", "hover", duration_s=0.2).summary
    with pytest.raises(TypeError, match="durations"):
        fly("mim", "hover", durations=0.2)


def test_a_flight_is_data_and_draws_nothing():
    # Pictures are flapmav_env.plots.flight.plot_flight(flight, path), never a method of the data.
    assert not hasattr(Flight, "plot")


def _history(**columns):
    """A flight's history of the given columns (the rest zero)."""
    n = len(next(iter(columns.values())))
    h = {name: np.zeros(n) for name in flight.HISTORY_COLUMNS}
    h.update({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    return h


def test_turn_row_measures_drift_reach_and_heading_from_the_history():
    # Straight to the target (0, 2) with a 0.3 m bulge sideways, 0.05 m short at the end.
    t = np.linspace(0.0, 4.0, 5)
    h = _history(
        t_s=t,
        x_m=[0, 0.1, 0.3, 0.1, 0.0],
        y_m=[0, 0.5, 1.0, 1.5, 1.95],
        x_ref_m=np.zeros(5),
        y_ref_m=[0, 0.5, 1, 1.5, 2],
        yaw=[0.0, 1.5, 3.0, -3.0, -2.5],
    )
    summary = {"energy_J": 9.0, "lost_control": False}
    r = flight.turn_row(Flight("mim", "turn", summary, h), "thesis")
    assert r["drift_m"] == pytest.approx(0.3) and r["closest_m"] == pytest.approx(0.05)
    assert r["reach_time_s"] == 4.0 and r["final_distance_m"] == pytest.approx(0.05)
    # The yaw is unwrapped across +-pi: 3 -> -3 rad is a turn of 2 pi - 6 rad, not -6.
    assert r["heading_change_deg"] == pytest.approx(math.degrees(2 * math.pi - 2.5))
    never = flight.turn_row(Flight("scfm", "turn", summary, {**h, "x_m": h["x_m"] + 1.0}))
    assert never["reach_time_s"] is None and "not reached" in flight.turn_markdown([never])


def test_the_turn_is_flown_and_the_roll_loop_is_only_an_option():
    assert fm.FlightConfig().to_dict()["steer"]["mim_roll_dk"] == 0.0, "the default is the thesis's MIM"
    looped = flight.with_roll_loop(None).to_dict()["steer"]
    assert {k: looped[k] for k in flight.ROLL_LOOP} == flight.ROLL_LOOP
    r = flight.turn_row(fly("mim", "turn", gains=flight.with_roll_loop(None)), "roll loop")
    assert r["reach_time_s"] is not None and r["drift_m"] < 0.2, r


def test_fast_flight_row_reads_top_and_final_speed():
    t = np.arange(0.0, 10.0, 1.0)
    vx = np.minimum(t, 4.0)  # the last 5 s (t >= 4) at 4 m/s
    summary = {"energy_J": 5.0, "duration_s": 10.0, "lost_control": False, "lost_control_reason": None}
    r = flight.fast_flight_row(Flight("scfm", "forward", summary, _history(t_s=t, vx_mps=vx)), "relative")
    assert (r["top_speed_mps"], r["final_speed_mps"], r["airflow"]) == (4.0, 4.0, "relative")
    assert "| SCFM | relative | 4.00 | 4.00 |" in flight.fast_markdown([r])


def test_the_active_pitch_energy_is_reported_apart_from_the_flights_energy():
    f = fly("scfm", "hover", duration_s=0.3)
    s = f.summary
    assert s["energy_pitch_J"] > 0
    assert s["energy_J"] == s["energy_stroke_J"]  # SCFM: no impedance term, and E_psi is not in it
    assert f.history["energy_pitch_J"][-1] - f.history["energy_pitch_J"][0] <= s["energy_pitch_J"] + 1e-12
    assert np.all(np.diff(f.history["energy_pitch_J"]) >= 0)


def test_the_active_pitch_rows_add_e_psi_to_scfm_and_compare_mim():
    flights = [fly(c, "hover", duration_s=0.3) for c in ("mim", "scfm")]
    (row,) = flight.active_pitch_rows(flights)
    scfm, mim = flights[1].summary, flights[0].summary
    assert row["scfm_active_J"] == scfm["energy_stroke_J"] + scfm["energy_pitch_J"]
    assert row["pitch_share"] == scfm["energy_pitch_J"] / scfm["energy_stroke_J"]
    assert row["mim_saves_vs_active"] == 1 - mim["energy_J"] / row["scfm_active_J"]
    table = flight.active_pitch_markdown([row])
    assert table.startswith("| maneuver | SCFM E_stroke (J) |") and "| hover |" in table


def test_the_pitch_readings_are_mean_powers_of_the_cores_readings_e_psi_first():
    flights = [fly(c, "hover", duration_s=0.3) for c in ("mim", "scfm")]
    rows = flight.pitch_reading_rows(flights)
    assert [(r["maneuver"], r["controller"]) for r in rows] == [("hover", "mim"), ("hover", "scfm")]
    for f, r in zip(flights, rows):
        s, d = f.summary, f.summary["duration_s"]
        assert r["spring_W"] == s["energy_pitch_J"] / d  # E_psi is the first reading
        readings = s["pitch_readings"]
        assert r["aero_inertial_W"] == (readings["aero_J"] + readings["inertial_J"]) / d
        assert r["spring_net_W"] <= r["spring_positive_W"] <= r["spring_W"]
        assert all(np.isfinite(v) for k, v in r.items() if k.endswith("_W"))
    # A flight that lost control has no row.
    lost = Flight("scfm", "hover", {**flights[1].summary, "lost_control": True}, flights[1].history)
    assert flight.pitch_reading_rows([lost]) == []
    table = flight.pitch_reading_markdown(rows)
    assert table.count("| hover |") == 2 and "nan" not in table.lower()


# A reference by hand: holds at 1 m to 2 s, rises 1 m/s to 5 m at 6 s, holds to 7 s,
# descends 2 m/s to 3 m at 8 s, holds to 10 s; sampled every 0.5 s.
HAND_T = np.arange(0.0, 10.01, 0.5)
HAND_Z = np.interp(HAND_T, [0, 2, 6, 7, 8, 10], [1, 1, 5, 5, 3, 3])


def test_the_phases_come_from_the_reference_hand_made():
    assert flight.reference_phases(HAND_T, HAND_Z) == {
        "climb_start_s": 2.0,
        "climb_end_s": 6.0,
        "descent_start_s": 7.0,
        "descent_end_s": 8.0,
    }
    # A top without a hold, and a descent that overshoots and comes back: the last arrival counts.
    t = np.arange(0.0, 6.01, 1.0)
    assert flight.reference_phases(t, np.array([0, 0, 2, 1, 0, 1, 1.0])) == {
        "climb_start_s": 1.0,
        "climb_end_s": 2.0,
        "descent_start_s": 2.0,
        "descent_end_s": 5.0,
    }


def test_a_reference_without_a_climb_or_a_descent_is_refused_by_name():
    with pytest.raises(ValueError, match="never rises above its start height"):
        flight.reference_phases(HAND_T, 5 - HAND_Z)
    with pytest.raises(ValueError, match="does not descend after its top"):
        flight.reference_phases(HAND_T, np.minimum(HAND_T, 4.0))
    with pytest.raises(ValueError, match="tol_m = -1"):
        flight.reference_phases(HAND_T, HAND_Z, tol_m=-1)
    with pytest.raises(ValueError, match="increasing"):
        flight.reference_phases(HAND_T[::-1], HAND_Z)


def test_the_phase_energy_is_interpolated_at_the_boundaries():
    # 2 W to 4 s, then 3 W: cumulative energy sampled every second.
    t = np.arange(0.0, 8.01, 1.0)
    e = np.where(t <= 4, 2 * t, 8 + 3 * (t - 4))
    assert flight.phase_energy(t, e, 1.0, 3.0) == (4.0, 2.0)
    spent, power = flight.phase_energy(t, e, 2.5, 6.5)  # 1.5 s at 2 W, 2.5 s at 3 W
    assert spent == pytest.approx(10.5) and power == pytest.approx(10.5 / 4)
    assert flight.phase_energy(t, e, 2.0, 9.0) is None  # past the samples: a shorter flight
    with pytest.raises(ValueError, match="end_s = 1.0 must be after start_s = 2.0"):
        flight.phase_energy(t, e, 2.0, 1.0)


def test_the_takeoff_phases_of_both_controllers_have_no_nan_and_add_up(tmp_path):
    rows = [flight.phase_row(fly(c, "takeoff-descent")) for c in flight.CONTROLLERS]
    for r in rows:
        # The reference (MODEL.md §7): up to 10 m from 0.5 s to 4.5 s, hover 1 s, down to 5 m by 9.5 s.
        assert (r["climb_start_s"], r["climb_end_s"]) == pytest.approx((0.5, 4.5), abs=2e-3)
        assert (r["descent_start_s"], r["descent_end_s"]) == pytest.approx((5.5, 9.5), abs=2e-3)
        for phase in ("climb", "descent"):
            duration = r[f"{phase}_end_s"] - r[f"{phase}_start_s"]
            assert r[f"{phase}_mean_power_W"] == pytest.approx(r[f"{phase}_energy_J"] / duration)
            assert 1.0 < r[f"{phase}_mean_power_W"] < 4.0
    from flapmav_env.study.tables import write_csv

    text = write_csv(tmp_path / "p.csv", rows, flight.PHASE_COLUMNS).read_text()
    assert "nan" not in text.lower()
    md = flight.phases_markdown(rows)
    assert "| MIM | 0.500 to 4.500 |" in md and "| SCFM |" in md
    with pytest.raises(ValueError, match="maneuver = 'hover'"):
        flight.phase_row(fly("mim", "hover"))


def test_the_committed_takeoff_phases_are_what_the_code_computes():
    committed = Path(__file__).resolve().parents[2] / "training" / "results" / "baselines" / "takeoff_phases.md"
    rows = [flight.phase_row(fly(c, "takeoff-descent")) for c in flight.CONTROLLERS]
    assert_reproduces(flight.phases_markdown(rows), committed, physics)
