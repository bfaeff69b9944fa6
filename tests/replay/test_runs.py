"""The runs of a replay (flapmav_env.replay.runs): a baseline's flight and an episode flown
through the environment."""

import numpy as np
import pytest

from flapmav_env import _core
from flapmav_env.replay import Run, episode
from flapmav_env.study.evaluation import baseline_agent, score
from flapmav_env.study.flight import fly


def test_a_flight_is_its_history():
    flight = fly("scfm", "hover", duration_s=0.5)
    run = Run.of_flight(flight)
    h = flight.history
    assert run.actuation == "scfm" and run.label == "SCFM" and run.end_s == pytest.approx(0.5)
    assert run.t_s.tolist() == h["t_s"].tolist()
    assert run.position_m[:, 2].tolist() == h["z_m"].tolist()
    assert run.omega.tolist() == h["cmd_omega"].tolist() and run.split[:, 1].tolist() == h["cmd_split_l"].tolist()


def test_an_episode_records_each_step_and_flies_as_the_evaluation_does():
    agent = baseline_agent("mim")
    run = episode(agent, "Hover", 1000)
    p = _core.Params()
    cycle = 2 * np.pi / p.stroke_omega
    assert run.label == "MIM" and run.actuation == "impedance"
    assert run.t_s[0] == 0.0 and np.diff(run.t_s) == pytest.approx(cycle)
    assert run.end_s == pytest.approx(1.0)
    assert run.omega == pytest.approx(p.stroke_omega) and run.split == pytest.approx(p.stroke_split)
    assert (np.diff(run.energy_J) > 0).all()
    # the same episode as the evaluation's first seed: its RMS error over the step ends
    row = score(agent, "Hover", [1000])
    assert run.error_m.max() < 0.05 and row["rms_error_m"] < 0.05
    assert np.linalg.norm(run.attitude, axis=1) == pytest.approx(1.0)


def test_an_scfm_episode_draws_the_commanded_stroke():
    run = episode(baseline_agent("scfm"), "Hover", 1000)
    assert run.actuation == "scfm"
    assert 0.4 <= run.split.min() and run.split.max() <= 0.6
    assert 2 * np.pi * 10 < run.omega.min() and run.omega.max() < 2 * np.pi * 40
