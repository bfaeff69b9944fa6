"""The Gymnasium environments (flapmav_env.envs): API conformance, single = vector, seeding,
autoreset, rewards, disturbances, errors."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import flapmav_env as fm
from flapmav_env.envs import TASKS, FlapMavVectorEnv
from flapmav_env.envs.config import default_env_config
from flapmav_env.envs.policies import BaselinePolicy
from flapmav_env.study.flight import fly


@pytest.mark.parametrize("task", TASKS)
def test_check_env_passes(task):
    env = gym.make(fm.env_id_of(task))
    with pytest.warns(UserWarning, match="infinity"):  # the observation space is unbounded
        check_env(env.unwrapped, skip_render_check=True)


def test_scfm_actuation_passes_check_env():
    env = gym.make("FlapMAV-Square-v4", actuation="scfm")
    assert env.action_space.shape == (4,)
    with pytest.warns(UserWarning, match="infinity"):
        check_env(env.unwrapped, skip_render_check=True)


def test_make_vec_is_native_and_steps_256_like_256_single_envs():
    n, steps = 256, 30
    kwargs = dict(duration_s=0.4, gust_force_N=2e-3, disturbance_torque_Nm=1e-6)  # 10-step episodes
    vec = gym.make_vec("FlapMAV-RandomWaypoints-v4", num_envs=n, **kwargs)
    assert isinstance(vec, FlapMavVectorEnv)
    singles = [gym.make("FlapMAV-RandomWaypoints-v4", **kwargs) for _ in range(n)]
    rng = np.random.default_rng(7)
    obs_v, _ = vec.reset(seed=100)
    obs_s = np.stack([e.reset(seed=100 + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    needs_reset = np.zeros(n, dtype=bool)
    episodes_ended = 0
    for _ in range(steps):
        actions = rng.uniform(-0.3, 0.3, size=(n, 5)).astype(np.float32)
        obs_v, rew_v, term_v, trunc_v, info_v = vec.step(actions)
        for i, env in enumerate(singles):
            if needs_reset[i]:  # NEXT_STEP: this step resets the episode that ended
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
                assert not info_v.get("_reward_position", np.zeros(n, bool))[i]
            else:
                o, r, te, tr, info = env.step(actions[i])
                assert info_v["reward_position"][i] == info["reward_position"]
                if te or tr:
                    assert info_v["episode_energy_J"][i] == info["episode_energy_J"]
            np.testing.assert_array_equal(obs_v[i], o)
            assert (rew_v[i], term_v[i], trunc_v[i]) == (r, te, tr)
            needs_reset[i] = te or tr
            episodes_ended += bool(te or tr)
    assert episodes_ended >= 2 * n  # the autoreset path was exercised


def test_same_step_autoreset_reports_final_obs_and_info():
    n = 4
    same = FlapMavVectorEnv("Hover", n, autoreset_mode="SameStep", duration_s=0.2)
    single = [fm.FlapMavEnv("Hover", duration_s=0.2) for _ in range(n)]
    obs, _ = same.reset(seed=3)
    for i, e in enumerate(single):
        e.reset(seed=3 + i)
    a = np.zeros((n, 5), dtype=np.float32)
    for _ in range(5):
        obs, r, te, tr, info = same.step(a)
        ref = [e.step(a[i]) for i, e in enumerate(single)]
    assert tr.all() and "final_obs" in info and info["_final_obs"].all()
    for i in range(n):
        np.testing.assert_array_equal(info["final_obs"][i], ref[i][0])
        assert info["final_info"]["episode_energy_J"][i] == ref[i][4]["episode_energy_J"]
    # The returned observation is already the next episode's first.
    assert not np.array_equal(obs[0], ref[0][0])


def test_reset_is_reproducible_per_seed_and_varies_without_one():
    env = fm.FlapMavEnv("Hover")
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    c, _ = env.reset(seed=12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    d, _ = env.reset()  # continues the seeded stream
    assert not np.array_equal(d, c)


def _run_vector_env(threads, n=70, steps=8):
    v = FlapMavVectorEnv("RandomWaypoints", n, threads=threads, gust_force_N=1e-3)
    v.reset(seed=5)
    out = []
    for k in range(steps):
        o, r, *_ = v.step(np.full((n, 5), 0.1 * np.sin(k), dtype=np.float32))
        out.append((o, r))
    return out


def test_thread_count_never_changes_the_numbers():
    # 70 environments: several lane groups per thread, and a partial one.
    for (o1, r1), (o2, r2), (o3, r3) in zip(_run_vector_env(1), _run_vector_env(2), _run_vector_env(3)):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(o1, o3)
        np.testing.assert_array_equal(r1, r3)


def _child_run(queue):
    queue.put(_run_vector_env(2, steps=3))


def test_a_forked_process_gets_its_own_worker_threads():
    import multiprocessing

    parent = _run_vector_env(2, steps=3)  # the parent's pool is running now
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child_run, args=(queue,))
    child.start()
    try:
        result = queue.get(timeout=60)  # the parent's threads are not in the child: no hang
    finally:
        child.join(timeout=10)
        if child.is_alive():
            child.kill()
    for (o1, r1), (o2, r2) in zip(parent, result):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)


def test_reward_terms_add_up_and_energy_is_the_benchmark_energy():
    env = fm.FlapMavEnv("Hover")
    obs, _ = env.reset(seed=0)
    policy = BaselinePolicy("mim", env)
    total = 0.0
    while True:
        obs, r, te, tr, info = env.step(policy.predict(obs)[0])
        terms = sum(info[k] for k in ("reward_alive", "reward_position", "reward_velocity", "reward_energy"))
        assert r == pytest.approx(terms, rel=1e-12)
        total += info["energy_J"]
        if te or tr:
            break
    assert not te and info["episode_energy_J"] == pytest.approx(total, rel=1e-9)
    # Hovering costs about what flapmav fly measures (the same energy model).
    assert info["episode_energy_J"] == pytest.approx(fly("mim", "hover").summary["energy_J"], rel=0.01)


def test_disturbances_push_the_vehicle():
    def drift(**kw):
        env = fm.FlapMavEnv("Hover", init_position_m=0.0, init_velocity_mps=0.0, init_pitch=0.0, **kw)
        obs, _ = env.reset(seed=1)
        policy = BaselinePolicy("mim", env)
        for _ in range(10):
            obs, *_ = env.step(policy.predict(obs)[0])
        return np.abs(obs[:3]).max()

    assert drift(disturbance_force_N=5e-3) > 3 * drift()


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(cycles_per_step=0), "cycles_per_step = 0.0 is outside the allowed range whole numbers in [1, 1000]"),
        (dict(w_energy=-1.0), "w_energy = -1.0 is outside"),
        (dict(init_pitch=2.0), "init_pitch = 2.0 rad"),
        (dict(actuation="pwm"), "unknown variant `pwm`"),
        (dict(wind=1.0), 'unknown environment argument "wind"'),
        (dict(residual="pid"), 'residual = "pid" is not one of "mim", "scfm"'),
        (dict(residual="scfm"), 'residual = "scfm" commands the "scfm" actuation, not actuation = "impedance"'),
        (dict(residual="mim", residual_fraction=2.0), "residual_fraction = 2.0 is outside the allowed range [0, 1]"),
        (dict(randomize={"m_body": 1.5}), "randomize.m_body = 1.5 is outside the allowed range [0, 1)"),
        (dict(randomize={"krot_min": 0.1}), 'randomize names "krot_min", which is not one of "rho"'),
        (dict(randomize={"stroke_amplitude": 0.8}), "randomize.stroke_amplitude = 0.8 reaches stroke_amplitude = "),
        (dict(obs_delay_steps=-1), "obs_delay_steps"),
        (dict(noise_position_m=-0.1), "noise_position_m = -0.1 m is outside the allowed range"),
    ],
)
def test_bad_env_arguments_are_named(kwargs, needle):
    with pytest.raises(ValueError) as e:
        fm.FlapMavEnv("Hover", **kwargs)
    assert needle in str(e.value)


def test_bad_actions_and_misuse_are_errors_not_clipping():
    env = fm.FlapMavEnv("Hover")
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(5, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action\[0\]\.2 = 1\.5 is outside the allowed range \[-1, 1\]"):
        env.step(np.array([0, 0, 1.5, 0, 0], dtype=np.float32))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, np.nan, 0, 0, 0], dtype=np.float32))


def test_losing_control_terminates_the_episode():
    env = fm.FlapMavEnv("Hover", max_error_m=0.05)
    env.reset(seed=0)
    for _ in range(100):
        _, r, te, tr, info = env.step(np.ones(5, dtype=np.float32))  # stiff springs: it falls
        if te:
            break
    assert te and not tr and info["lost_control"] and info["reward_alive"] == 0.0


def test_env_defaults_come_from_rust():
    d = default_env_config()
    assert d["cycles_per_step"] == 1 and d["task"] == "Hover" and len(d["preview_s"]) == 3


def test_the_old_argument_names_still_work_with_a_warning():
    with pytest.warns(DeprecationWarning, match="gust_force_N"):
        old = FlapMavVectorEnv("Hover", 2, gust_force=1e-3)
    new = FlapMavVectorEnv("Hover", 2, gust_force_N=1e-3)
    a = np.zeros((2, 5), np.float32)
    np.testing.assert_array_equal(old.reset(seed=3)[0], new.reset(seed=3)[0])
    np.testing.assert_array_equal(old.step(a)[0], new.step(a)[0])


@pytest.mark.parametrize(("controller", "actuation"), [("mim", "impedance"), ("scfm", "scfm")])
def test_every_episode_lasts_exactly_its_duration(controller, actuation):
    # SCFM's cycles are longer or shorter than nominal: the last one is cut short on the duration.
    env = fm.FlapMavEnv("Square", actuation=actuation, duration_s=1.23)
    obs, _ = env.reset(seed=0)
    truncated = terminated = False
    steps = 0
    while not (truncated or terminated):
        obs, _, terminated, truncated, info = env.step(env.baseline_action(controller, obs))
        steps += 1
    assert truncated and not terminated
    assert info["time_s"] == pytest.approx(1.23, abs=1e-9)
    assert steps == math.ceil(1.23 / 0.04 - 1e-9) or actuation == "scfm"


def test_render_mode_is_accepted_and_rgb_array_frames_are_drawn():
    for mode in (None, "rgb_array"):
        env = gym.make("FlapMAV-Hover-v4", render_mode=mode)
        env.reset(seed=0)
        env.step(np.zeros(5, np.float32))
        frame = env.render()
        if mode is None:
            assert frame is None
        else:
            assert frame.shape == (360, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0
    assert gym.make("FlapMAV-Hover-v4").metadata["render_fps"] == pytest.approx(25.0)
    with pytest.raises(ValueError, match="render_mode = 'video'"):
        fm.FlapMavEnv("Hover", render_mode="video")
    vec = gym.make_vec("FlapMAV-Hover-v4", num_envs=3, render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert isinstance(frames, tuple) and len(frames) == 3 and frames[0].shape == (360, 640, 3)


def test_record_video_writes_a_playable_file(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make("FlapMAV-Hover-v4", render_mode="rgb_array", duration_s=0.4),
        str(tmp_path / "videos"),
        disable_logger=True,
    )
    env.reset(seed=0)
    done = False
    while not done:
        _, _, te, tr, _ = env.step(np.zeros(5, np.float32))
        done = te or tr
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    from moviepy import VideoFileClip

    clip = VideoFileClip(str(videos[0]))
    assert clip.duration == pytest.approx(0.4, abs=0.1) and clip.size == [640, 360]
    clip.close()


def test_reset_mask_resets_only_the_masked_sub_environments_as_sync_vector_env_does():
    n = 3
    kwargs = dict(duration_s=0.4, gust_force_N=1e-3)
    native = FlapMavVectorEnv("Hover", n, autoreset_mode=gym.vector.AutoresetMode.DISABLED, **kwargs)
    sync = gym.vector.SyncVectorEnv(
        [lambda: fm.FlapMavEnv("Hover", **kwargs) for _ in range(n)], autoreset_mode=gym.vector.AutoresetMode.DISABLED
    )
    for env in (native, sync):
        env.reset(seed=4)
    actions = np.full((n, 5), 0.05, np.float32)
    for _ in range(3):
        a, b = native.step(actions), sync.step(actions)
        np.testing.assert_array_equal(a[0], b[0])
    mask = np.array([True, False, True])
    obs_a, _ = native.reset(seed=10, options={"reset_mask": mask})
    obs_b, _ = sync.reset(seed=10, options={"reset_mask": mask})
    np.testing.assert_array_equal(obs_a, obs_b)
    for _ in range(7):  # through the episodes' ends
        a, b = native.step(actions), sync.step(actions)
        for x, y in zip(a[:4], b[:4]):
            np.testing.assert_array_equal(x, y)
        if (a[2] | a[3]).all():
            break
    with pytest.raises(ValueError, match="ended"):
        native.step(actions)  # DISABLED: an ended episode must be reset first
    with pytest.raises(ValueError, match="reset_mask must be a bool array of shape"):
        native.reset(options={"reset_mask": [1, 0, 1]})


def test_wrongly_shaped_actions_and_seed_lists_are_errors_not_reinterpreted():
    vec = FlapMavVectorEnv("Hover", 2)
    vec.reset(seed=0)
    for shape in ((5, 2), (10,), (2, 4)):
        with pytest.raises(ValueError, match=r"actions have shape .* expected \(2, 5\)"):
            vec.step(np.zeros(shape, np.float32))
    with pytest.raises(ValueError, match="list of num_envs = 2 seeds, got a list of 3"):
        vec.reset(seed=[1, 2, 3])
    single = fm.FlapMavEnv("Hover")
    single.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected \(5,\)"):
        single.step(np.zeros((1, 5), np.float32))


def test_an_environment_refuses_to_step_after_close():
    vec = FlapMavVectorEnv("Hover", 2)
    vec.reset(seed=0)
    vec.close()
    with pytest.raises(RuntimeError, match="after close"):
        vec.step(np.zeros((2, 5), np.float32))
    single = fm.FlapMavEnv("Hover")
    single.reset(seed=0)
    single.close()
    with pytest.raises(RuntimeError, match="after close"):
        single.step(np.zeros(5, np.float32))


def test_the_zero_action_hovers():
    env = fm.FlapMavEnv("Hover", init_position_m=0.0, init_velocity_mps=0.0, init_pitch=0.0)
    env.reset(seed=0)
    for _ in range(25):  # one second, open loop
        obs, _, terminated, _, info = env.step(np.zeros(5, np.float32))
    # v2's action 0 fell 1.2 m in this second; open loop, the trimmed vehicle drifts some cm.
    assert not terminated and info["tracking_error_m"] < 0.25
    np.testing.assert_allclose(obs[21:26], 0.0, atol=1e-6)  # the filters sit on k_op, psi0 = 0, beta = 0


def test_the_info_reports_the_tracking_error_uncapped():
    env = fm.FlapMavEnv("Hover", max_error_m=0.02)
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, _, info = env.step(np.ones(5, np.float32))
        if terminated:
            break
    assert terminated and info["lost_control"] and info["tracking_error_m"] > 0.02


@pytest.mark.filterwarnings("ignore:FigureCanvasAgg is non-interactive")
def test_the_human_mode_needs_a_display_and_shows_each_step_in_a_window(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="render_mode = 'human' needs a display"):
        gym.make("FlapMAV-Hover-v4", render_mode="human")
    # With a display, the window is matplotlib's; the Agg backend stands in for a screen here.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.setenv("DISPLAY", ":0")
    env = gym.make("FlapMAV-Hover-v4", render_mode="human", duration_s=0.2)
    env.reset(seed=0)
    env.step(np.zeros(5, np.float32))
    image = plt.figure("flapmav").axes[0].images[0].get_array()
    assert image.ndim == 3 and image.shape[2] == 3
    first = np.array(image)
    env.step(np.zeros(5, np.float32))
    assert not np.array_equal(first, plt.figure("flapmav").axes[0].images[0].get_array()), "each step shows its frame"
    env.close()
    plt.close("all")


def test_the_vehicle_may_be_given_as_a_dict_of_its_fields():
    # A training config's [env.params] table (a sweep over vehicle parameters) arrives as a dict.
    a = FlapMavVectorEnv("Hover", 2, params={"rho": 1.1})
    b = FlapMavVectorEnv("Hover", 2, params=fm.Params(rho=1.1))
    c = FlapMavVectorEnv("Hover", 2)
    act = np.full((2, 5), 0.1, dtype=np.float32)
    for env in (a, b, c):
        env.reset(seed=[1, 2])
    ra, rb, rc = (env.step(act)[0] for env in (a, b, c))
    np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(ra, rc)
    assert fm.FlapMavEnv("Hover", params={"rho": 1.1}).reset(seed=1)[0].shape == (35,)
    with pytest.raises((TypeError, ValueError), match="rhoo"):
        FlapMavVectorEnv("Hover", 1, params={"rhoo": 1.1})


@pytest.mark.parametrize("controller", ["mim", "scfm"])
def test_a_residual_env_at_the_zero_action_flies_its_baseline_and_corrects_it_otherwise(controller):
    actuation = "impedance" if controller == "mim" else "scfm"
    residual = gym.make_vec("FlapMAV-Circle-v4", num_envs=3, residual=controller, actuation=actuation)
    plain = gym.make_vec("FlapMAV-Circle-v4", num_envs=3, actuation=actuation)
    baseline = BaselinePolicy(controller, plain)
    o_res, _ = residual.reset(seed=11)
    o_plain, _ = plain.reset(seed=11)
    zero = np.zeros(residual.action_space.shape, dtype=np.float32)
    for _ in range(25):
        o_res, r_res, *_ = residual.step(zero)
        o_plain, r_plain, *_ = plain.step(baseline.predict(o_plain)[0])
        assert np.array_equal(o_res, o_plain) and np.array_equal(r_res, r_plain)
    # A correction changes the flight; out-of-range actions are refused, not clipped.
    o_res, *_ = residual.step(zero + 1.0)
    o_plain, *_ = plain.step(baseline.predict(o_plain)[0])
    assert not np.array_equal(o_res, o_plain)
    with pytest.raises(ValueError, match=r"action\[0\]\.1 = 1\.5 is outside the allowed range \[-1, 1\]"):
        residual.step(np.where(np.arange(zero.shape[1]) == 1, 1.5, 0.0).astype(np.float32) + zero)


def test_randomised_vehicles_are_drawn_per_episode_and_vehicle_from_the_seed():
    env = FlapMavVectorEnv("Hover", 6, randomize={"m_body": 0.2, "k_rot_gain": 0.1})
    nominal = fm.Params()

    def draws():
        return [(env.model(i)["m_body"], env.model(i)["k_rot_gain"]) for i in range(6)]

    env.reset(seed=list(range(6)))
    first = draws()
    assert len(set(first)) == 6
    assert all(abs(m / nominal.m_body - 1) <= 0.2 and abs(g - 1) <= 0.1 for m, g in first)
    assert all(env.model(i)["b_psi"] == nominal.b_psi for i in range(6)), "only the named parameters vary"
    env.reset(seed=list(range(6)))
    assert draws() == first, "seeded"
    env.reset()
    assert draws() != first, "a new draw at every reset"
    env.reset(seed=list(range(6)))
    plain = FlapMavVectorEnv("Hover", 2)
    plain.reset(seed=[0, 1])
    assert plain.model(1) == nominal.to_dict(), "none named: the environment's own model"
    with pytest.raises(ValueError, match=r"i = 6 is outside the allowed range \[0, 5\]"):
        env.model(6)
    single = fm.FlapMavEnv("Hover", randomize={"m_body": 0.2, "k_rot_gain": 0.1})
    single.reset(seed=3)
    assert single.model() == env.model(3), "the single environment draws as sub-environment 3 does"


def test_a_heavier_vehicle_sinks_under_mim_and_delays_change_what_it_flies():
    def flown(**kw):
        env = FlapMavVectorEnv("Hover", 4, **kw)
        policy = BaselinePolicy("mim", env)
        obs, _ = env.reset(seed=[0, 1, 2, 3])
        z = []
        for _ in range(10):
            obs, _, _, _, _ = env.step(policy.predict(obs)[0])
            z.append(obs[:, 2].mean())  # the height error
        return obs, np.mean(z)

    base_obs, base = flown()
    _, heavy = flown(randomize={"m_body": [1.1, 1.1]})  # heavier than MIM is tuned for
    assert heavy < base - 1e-3
    late_obs, _ = flown(obs_delay_steps=2, action_delay_steps=1)
    assert not np.array_equal(late_obs, base_obs)
