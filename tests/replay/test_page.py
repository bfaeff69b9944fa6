"""The data a replay page gets (flapmav_env.replay.page) and the file write() makes: rows equal
the flight's history, the wings' samples follow the stroke, --every thins, the size limit
holds and names the --every that fits."""

import json
import math
import re

import numpy as np
import pytest

from flapmav_env import _core, replay
from flapmav_env.replay import page
from flapmav_env.replay.runs import Run
from flapmav_env.study.flight import fly


@pytest.fixture(scope="module")
def flight():
    return fly("mim", "square", duration_s=2.0)


def _data_of(html_text):
    found = re.search(r"const DATA = (\{.*?\});\n", html_text, re.S)
    assert found, "the page holds its data"
    return json.loads(found.group(1).replace("<\\/", "</"))


def test_the_page_rows_are_the_history_rows(flight):
    h = flight.history
    run = page.run_data(Run.of_flight(flight))
    assert run["t"] == pytest.approx(h["t_s"].tolist(), abs=1e-6)
    assert np.array(run["position"]) == pytest.approx(np.stack([h["x_m"], h["y_m"], h["z_m"]], 1), abs=1e-4)
    assert np.array(run["reference"]) == pytest.approx(
        np.stack([h["x_ref_m"], h["y_ref_m"], h["z_ref_m"]], 1), abs=1e-4
    )
    assert run["energy"] == pytest.approx(h["energy_J"].tolist(), abs=1e-5)
    assert np.array(run["krot"]) == pytest.approx(np.stack([h["krot_r"], h["krot_l"]], 1), rel=1e-3)
    assert run["bias"] == pytest.approx(h["bias"].tolist(), abs=1e-4)
    error = np.hypot(np.hypot(h["x_m"] - h["x_ref_m"], h["y_m"] - h["y_ref_m"]), h["z_m"] - h["z_ref_m"])
    assert run["error"] == pytest.approx(error.tolist(), abs=1e-4)
    assert run["label"] == "MIM" and run["actuation"] == "impedance"


def test_the_attitude_is_the_historys_roll_pitch_and_yaw():
    from flapmav_env.envs.render import Pose

    rng = np.random.default_rng(0)
    angles = rng.uniform(-1, 1, (20, 3))
    q = replay.quaternion_xyz(angles[:, 0], angles[:, 1], angles[:, 2])
    assert np.linalg.norm(q, axis=1) == pytest.approx(1.0)
    for (r, p, y), (x, yy, z, w) in zip(angles, q):
        # the rotation matrix of the quaternion against the frames' own X-Y'-Z'' rotation
        m = np.array(
            [
                [1 - 2 * (yy * yy + z * z), 2 * (x * yy - w * z), 2 * (x * z + w * yy)],
                [2 * (x * yy + w * z), 1 - 2 * (x * x + z * z), 2 * (yy * z - w * x)],
                [2 * (x * z - w * yy), 2 * (yy * z + w * x), 1 - 2 * (x * x + yy * yy)],
            ]
        )
        history = {k: np.zeros(1) for k in _core_history_columns()}
        history.update(roll=np.array([r]), pitch=np.array([p]), yaw=np.array([y]))
        assert m == pytest.approx(Pose.of_history(history, 0).rotation, abs=1e-12)


def _core_history_columns():
    return [c["name"] for c in _core.LOG_COLUMNS]


def test_every_keeps_every_nth_row_and_the_last(flight):
    full = page.run_data(Run.of_flight(flight))
    thin = page.run_data(Run.of_flight(flight), every=7)
    n = len(full["t"])
    kept = sorted(set(range(0, n, 7)) | {n - 1})
    assert thin["t"] == [full["t"][k] for k in kept]
    assert thin["position"] == [full["position"][k] for k in kept]
    assert len(thin["wings"]) == len(kept)


def test_the_wings_are_sampled_within_each_cycle_along_the_stroke(flight):
    run = Run.of_flight(flight)
    p = _core.Params()
    samples = page.wing_samples(run, np.array([0, 10, len(run.t_s) - 1]))
    assert samples.shape == (3, page.SAMPLES_PER_CYCLE, 4) and page.SAMPLES_PER_CYCLE >= 8
    for j, k in enumerate([0, 10, len(run.t_s) - 1]):
        # a cycle starts at the front of the stroke, phi = beta_phi + A0 (MODEL.md §2.1)
        assert samples[j, 0, 0] == pytest.approx(run.bias[k] + p.stroke_amplitude)
        assert samples[j, page.SAMPLES_PER_CYCLE // 2, 0] == pytest.approx(run.bias[k] - p.stroke_amplitude)
        for side in (0, 1):
            avg = _core.stroke_average(run.krot[k, side], run.psi0[k, side], bias=run.bias[k], omega=run.omega[k])
            psi = samples[j, :, 2 * side + 1]
            assert avg.pitch_min - 1e-12 <= psi.min() and psi.max() <= avg.pitch_max + 1e-12
            assert psi.max() - psi.min() > 0.5 * (avg.pitch_max - avg.pitch_min), "the wing visibly pitches"


def test_the_split_stroke_is_continuous_and_backstroke_first():
    tau = np.linspace(0, 1, 2001)
    phi = page.stroke_angle(tau, 0.1, 1.0, 0.4)
    assert np.abs(np.diff(phi)).max() < 0.01
    assert phi[0] == pytest.approx(1.1) and phi[800] == pytest.approx(-0.9)  # the back at tau = delta
    assert (page.stroke_direction(tau[1:800], 0.4) < 0).all() and (page.stroke_direction(tau[801:-1], 0.4) > 0).all()


def test_write_inlines_three_and_the_data_and_fetches_nothing(tmp_path, flight):
    path = replay.write(tmp_path / "r.html", flight)
    text = path.read_text()
    assert "REVISION" in text and "OrbitControls" in text
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|https?://[^\s\"']*\.(js|css)", text)
    data = _data_of(text)
    assert data["runs"][0]["t"] == pytest.approx(flight.history["t_s"].tolist(), abs=1e-6)
    assert data["end_s"] == pytest.approx(2.0)


def test_a_page_over_the_limit_names_the_every_that_fits(tmp_path, flight):
    three = len(replay.three_js().encode())
    full = len(replay.write(tmp_path / "full.html", flight).read_text().encode())
    limit = full - (full - three) // 2  # half the data
    with pytest.raises(ValueError, match=r"over the .* MB limit: keep fewer rows with --every (\d+)") as e:
        replay.write(tmp_path / "big.html", flight, max_bytes=limit)
    every = int(re.search(r"--every (\d+)", str(e.value)).group(1))
    assert every >= 2
    assert len(replay.write(tmp_path / "thin.html", flight, every=every, max_bytes=limit).read_text().encode()) <= limit
    assert not (tmp_path / "big.html").exists()


def _synthetic(label, rows, seed):
    """A run of ``rows`` cycles with values of full precision: the largest page per row."""
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * 0.04
    return Run(
        label=label,
        actuation="impedance",
        t_s=t,
        position_m=rng.normal(0, 1, (rows, 3)),
        reference_m=rng.normal(0, 1, (rows, 3)),
        velocity_mps=rng.normal(0, 1, (rows, 3)),
        attitude=replay.quaternion_xyz(*rng.uniform(-0.5, 0.5, (3, rows))),
        krot=rng.uniform(2e-3, 2e-2, (rows, 2)),
        psi0=rng.uniform(-0.3, 0.3, (rows, 2)),
        bias=rng.uniform(-0.2, 0.2, rows),
        omega=np.full(rows, 2 * math.pi * 25),
        split=np.full((rows, 2), 0.5),
        energy_J=np.cumsum(rng.uniform(0, 0.1, rows)),
        end_s=rows * 0.04,
    )


def test_a_25_s_flight_side_by_side_stays_under_5_mb(tmp_path):
    rows = 625  # 25 s at 25 Hz, one row a cycle
    runs = [_synthetic("a", rows, 0), _synthetic("b", rows, 1)]
    size = replay.write(tmp_path / "r.html", runs).stat().st_size
    assert size < replay.MAX_BYTES
    print(f"a 25 s side-by-side page: {size / 1e6:.2f} MB")


def test_bad_runs_are_named():
    with pytest.raises(ValueError, match="runs is empty"):
        page.page_data([])
    with pytest.raises(ValueError, match="every = 0 is outside the allowed range"):
        page.page_data([_synthetic("a", 3, 0)], every=0)
    with pytest.raises(ValueError, match=r"position_m has shape \(2, 3\), not \(3, 3\)"):
        r = _synthetic("a", 3, 0)
        Run(**{**r.__dict__, "position_m": r.position_m[:2]})
    with pytest.raises(TypeError, match="a run is a Run or a Flight, not dict"):
        replay.write("never.html", [{}])


def test_missing_three_js_names_the_package(tmp_path):
    with pytest.raises(FileNotFoundError, match="libjs-three"):
        page.three_js(tmp_path)
