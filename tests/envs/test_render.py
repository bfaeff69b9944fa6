"""The frames of flapmav_env.envs.render: size, content that follows the state, and tiling."""

import dataclasses
import json

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.envs.render import Pose, Renderer, tile
from flapmav_env.study.flight import fly


def _pose(**kwargs):
    env = fm.FlapMavEnv("Hover", **kwargs)
    env.reset(seed=0)
    return Pose.of_state(json.loads(env._batch.state_json(0)), np.zeros(3))


def test_a_frame_has_the_asked_size_and_follows_the_pose():
    pose = _pose()
    r = Renderer(size=(320, 200))
    r.record(pose)
    frame = r.frame(pose)
    assert frame.shape == (200, 320, 3) and frame.dtype == np.uint8
    biased = dataclasses.replace(pose, bias=0.3)  # the stroke arc and the wings move with beta_phi
    assert not np.array_equal(r.frame(biased), frame)
    moved = dataclasses.replace(pose, position_m=np.array([0.2, 0.0, 0.1]))
    assert not np.array_equal(r.frame(moved), frame)
    with pytest.raises(ValueError, match=r"size = \(100, 50\)"):
        Renderer(size=(100, 50))


def test_a_flight_log_row_gives_the_attitude_of_the_state_it_was_logged_from():
    env = fm.FlapMavEnv("Hover", init_pitch=0.3)
    env.reset(seed=3)
    for _ in range(5):
        env.step(np.array([0.3, -0.2, 0.1, 0.4, 0.2], np.float32))  # asymmetric: roll and yaw too
    state = Pose.of_state(json.loads(env._batch.state_json(0)), np.zeros(3))
    m = state.rotation
    # The logs' roll, pitch and yaw (X-Y'-Z'', VehicleState::roll_pitch_yaw).
    angles = {
        "roll": [np.arctan2(-m[1, 2], m[2, 2])],
        "pitch": [np.arcsin(m[0, 2])],
        "yaw": [np.arctan2(-m[0, 1], m[0, 0])],
    }
    assert min(abs(a[0]) for a in angles.values()) > 1e-4
    row = {**fly("mim", "hover", duration_s=0.1).history, **angles}
    np.testing.assert_allclose(Pose.of_history({k: v[:1] for k, v in row.items()}, 0).rotation, m, atol=1e-12)
    assert Pose.of_history(row, 0).psi is None


def test_tile_lays_frames_out_in_a_grid():
    frames = [np.full((2, 3, 3), k, np.uint8) for k in range(3)]
    out = tile(frames)
    assert out.shape == (4, 6, 3)
    assert (
        (out[:2, :3] == 0).all()
        and (out[:2, 3:] == 1).all()
        and (out[2:, :3] == 2).all()
        and (out[2:, 3:] == 255).all()
    )
    with pytest.raises(ValueError):
        tile([])


def test_side_by_side_writes_a_small_labelled_animation(tmp_path):
    pytest.importorskip("moviepy")
    from PIL import Image

    from flapmav_env.envs.render import side_by_side

    r = Renderer()
    pose = _pose()
    a = [r.frame(dataclasses.replace(pose, bias=0.02 * k)) for k in range(10)]
    b = [r.frame(dataclasses.replace(pose, bias=-0.02 * k)) for k in range(6)]  # shorter: holds its last frame
    side_by_side({"PPO": a, "MIM": b}, str(tmp_path / "x.gif"), fps=25.0)
    gif = Image.open(tmp_path / "x.gif")
    assert gif.size == (640, 180) and gif.n_frames >= 2


def test_a_pose_at_time_zero_starts_a_new_path():
    r, pose = Renderer(), _pose()
    later = dataclasses.replace(pose, time_s=0.04, position_m=pose.position_m + 0.01)
    for p in (pose, later, later):
        r.record(p)
    assert len(r._path) == 3
    r.record(pose)  # a new episode
    assert len(r._path) == 1
