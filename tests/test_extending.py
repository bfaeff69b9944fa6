"""The walkthroughs of docs/extending.md, done for real: a toy task and a toy controller are
added to a copy of the repository by one row each, in the registries' own files and nowhere
else, and the copy is built; then the task flies, trains a PPO step and is scored by the
evaluation, and the controller flies it from Python and from the command line.

The copy's extension is built in debug mode with light optimisation (a minute or two on a
fresh machine; the dependencies are kept in target/extending for the next run).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TASKS_RS = Path("rust/flapmav-core/src/task.rs")
CONTROLLERS_RS = Path("rust/flapmav-core/src/control/registry.rs")

#: The task's row and reference function: a 0.3 m hop, up and back down, in 3 s.
TASK_ROW = '    TaskSpec::maneuver("Hop", "hop", 3.0, "A 0.3 m hop.", hop),\n'
TASK_FN = """
/// A 0.3 m hop: up by t = 1.5 s, back down by 2.5 s (the extension guide's example).
fn hop() -> Vec<Segment> {
    moves(&[(0.5, 0.0, 0.0), (1.5, 0.0, 0.3), (2.5, 0.0, 0.0)])
}
"""
#: The controller's row and its code: MIM under another name, its output held as MIM's.
CONTROLLER_ROW = """    ControllerSpec {
        name: "toy",
        actuation: Actuation::Impedance,
        build: |p, gains, k_op| Box::new(Toy(Mim::trimmed(p, gains, k_op))),
        gains: &["pitch", "steer", "mim"],
        doc: "A toy: MIM's commands under its own name (the extension guide's example).",
    },
"""
CONTROLLER_FN = """
/// The extension guide's toy controller: MIM's commands, under its own name.
struct Toy(Mim);

impl Controller for Toy {
    fn name(&self) -> &'static str {
        "toy"
    }
    fn k_op(&self) -> f64 {
        self.0.k_op()
    }
    fn command_from(&self, input: &super::input::ControlInput) -> crate::vehicle::CycleCommand {
        self.0.command_from(input)
    }
}
"""


def _insert_row(text: str, table: str, row: str) -> str:
    """``text`` with ``row`` added as the last row of the table that starts at ``table``."""
    start = text.index(table)
    end = text.index("\n];\n", start)
    return text[: end + 1] + row + text[end + 1 :]


def _copy(dest: Path) -> None:
    for name in ("Cargo.toml", "Cargo.lock", "pyproject.toml"):
        shutil.copy(ROOT / name, dest / name)
    ignore = shutil.ignore_patterns("target", "__pycache__", "*.so", "fuzz", "tests")
    shutil.copytree(ROOT / "rust", dest / "rust", ignore=ignore)
    shutil.copytree(ROOT / "flapmav_env", dest / "flapmav_env", ignore=ignore)


@pytest.fixture(scope="module")
def extended(tmp_path_factory):
    """A copy of the repository with the toy rows, built: its root."""
    if shutil.which("cargo") is None:
        pytest.skip("needs cargo")
    dest = tmp_path_factory.mktemp("extended")
    _copy(dest)
    tasks, controllers = dest / TASKS_RS, dest / CONTROLLERS_RS
    tasks.write_text(_insert_row(tasks.read_text(), "pub const TASKS: &[TaskSpec] = &[", TASK_ROW) + TASK_FN)
    controllers.write_text(
        _insert_row(controllers.read_text(), "pub const CONTROLLERS: &[ControllerSpec] = &[", CONTROLLER_ROW)
        + CONTROLLER_FN
    )
    # One row each, in the registries' files and nowhere else: the copy differs from the
    # repository in these two files, and by these lines only.
    changed = [p for p in (TASKS_RS, CONTROLLERS_RS) if (dest / p).read_text() != (ROOT / p).read_text()]
    assert changed == [TASKS_RS, CONTROLLERS_RS]
    env = {
        **os.environ,
        "CARGO_TARGET_DIR": str(ROOT / "target" / "extending"),
        "CARGO_PROFILE_DEV_OPT_LEVEL": "1",
        "CARGO_PROFILE_DEV_DEBUG": "0",
    }
    build = subprocess.run(
        ["cargo", "build", "--quiet", "--locked", "-p", "flapmav-py", "--manifest-path", str(dest / "Cargo.toml")],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert build.returncode == 0, build.stderr[-4000:]
    shutil.copy(ROOT / "target" / "extending" / "debug" / "lib_core.so", dest / "flapmav_env" / "_core.abi3.so")
    return dest


def _python(root: Path, code: str, timeout: float = 600) -> str:
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    return out.stdout


def test_the_rows_reach_every_list_that_names_tasks_and_controllers(extended):
    out = json.loads(
        _python(
            extended,
            """
            import json, flapmav_env, gymnasium as gym
            from flapmav_env import _core
            from flapmav_env.envs import TASKS
            from flapmav_env.envs.policies import ACTUATION
            from flapmav_env.study.evaluation import MANEUVER_TASKS, baseline_agents
            from flapmav_env.study.flight import CONTROLLERS, MANEUVERS
            assert flapmav_env.__file__.startswith(ROOT), flapmav_env.__file__
            print(json.dumps({"tasks": TASKS, "maneuver_tasks": MANEUVER_TASKS, "maneuvers": MANEUVERS,
                              "controllers": CONTROLLERS, "actuation": ACTUATION,
                              "agents": [a.name for a in baseline_agents()],
                              "registered": "FlapMAV-Hop-v4" in gym.registry}))
            """.replace("ROOT", repr(str(extended))),
        )
    )
    assert out["tasks"][-2:] == ["RandomRegimes", "Hop"] and "Hop" in out["maneuver_tasks"]
    assert out["maneuvers"][-1] == "hop" and out["controllers"][-1] == "toy"
    assert out["actuation"]["toy"] == "impedance" and out["agents"][-1] == "TOY" and out["registered"]


def test_the_toy_controller_flies_the_toy_task_from_python_and_the_command_line(extended, tmp_path):
    out = json.loads(
        _python(
            extended,
            """
            import json
            from flapmav_env.study.flight import fly
            toy, mim = fly("toy", "hop"), fly("mim", "hop")
            print(json.dumps({"toy": toy.summary, "mim": mim.summary}))
            """,
        )
    )
    assert not out["toy"]["lost_control"] and out["toy"]["rms_error_m"] < 0.05
    assert out["toy"] == out["mim"]  # MIM's commands: the same flight, bit for bit
    cli = subprocess.run(
        [
            sys.executable,
            "-m",
            "flapmav_env",
            "fly",
            "--controller",
            "toy",
            "--maneuver",
            "hop",
            "--json",
            "--csv",
            str(tmp_path / "hop.csv"),
        ],
        cwd=extended,
        env={**os.environ, "PYTHONPATH": str(extended)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert cli.returncode == 0, cli.stderr[-4000:]
    assert json.loads(cli.stdout)["rms_error_m"] == out["toy"]["rms_error_m"]
    assert (tmp_path / "hop.csv").read_text().count("\n") > 50  # a row per stroke cycle of 3 s


def test_the_toy_task_trains_a_ppo_step_and_is_scored_by_the_evaluation(extended):
    pytest.importorskip("stable_baselines3")
    out = json.loads(
        _python(
            extended,
            """
            import json
            import gymnasium as gym
            import torch
            from stable_baselines3 import PPO
            import flapmav_env
            from flapmav_env.envs.sb3 import FlapMavVecEnv
            from flapmav_env.study.evaluation import Agent, baseline_agent, score

            torch.set_num_threads(1)
            env = gym.make("FlapMAV-Hop-v4")
            obs, _ = env.reset(seed=0)
            model = PPO("MlpPolicy", FlapMavVecEnv("FlapMAV-Hop-v4", 2), n_steps=8, batch_size=16, n_epochs=1, seed=0)
            model.learn(16)
            learned = Agent("PPO", {}, lambda venv: (lambda o: model.predict(o, deterministic=True)[0]))
            rows = [score(a, "Hop", [1000, 1001]) for a in (learned, baseline_agent("toy"), baseline_agent("mim"))]
            print(json.dumps({"steps": model.num_timesteps, "rows": rows}))
            """,
        )
    )
    assert out["steps"] == 16
    learned, toy, mim = out["rows"]
    assert learned["maneuver"] == toy["maneuver"] == "Hop" and learned["seeds"] == 2
    assert toy["lost_control_rate"] == 0 and toy["rms_error_m"] < 0.05
    assert {k: v for k, v in toy.items() if k != "agent"} == {k: v for k, v in mim.items() if k != "agent"}


def _after(name: str, anchor: str, text: str) -> tuple[str, str, str]:
    return name, anchor, anchor + text


REWARD_RS, CONFIG_RS, SPACES_RS = (
    "rust/flapmav-core/src/env/reward.rs",
    "rust/flapmav-core/src/env/config.rs",
    "rust/flapmav-core/src/env/spaces.rs",
)
#: The guide's reward term and observation term, as its edits: (file, old text, new text).
TILT_EDITS = [
    # reward.rs: the StepInfo field, the table row, its info entry, its value, its place in the sum.
    _after(
        REWARD_RS,
        "    pub reward_energy: f64,\n",
        "    /// -w_tilt tilt, tilt the angle between body z and world Z (rad).\n    pub reward_tilt: f64,\n",
    ),
    (REWARD_RS, "pub const REWARD_TERMS: [RewardTerm; 4] = [", "pub const REWARD_TERMS: [RewardTerm; 5] = ["),
    _after(
        REWARD_RS,
        "        get: |i| i.reward_energy,\n    },\n",
        '    RewardTerm {\n        name: "reward_tilt",\n        settings: &["w_tilt"],\n'
        '        formula: "-w_tilt tilt, tilt the angle between body z and world Z (rad)",\n'
        '        doc: "keeps the body upright",\n        get: |i| i.reward_tilt,\n    },\n',
    ),
    (REWARD_RS, "pub const INFO_FIELDS: [InfoField; 11] = [", "pub const INFO_FIELDS: [InfoField; 12] = ["),
    _after(REWARD_RS, "    term_field(&REWARD_TERMS[3]),\n", "    term_field(&REWARD_TERMS[4]),\n"),
    _after(
        REWARD_RS,
        "        reward_velocity: -cfg.w_velocity * -(-error_rate / cfg.velocity_scale_mps).exp_m1(),\n",
        "        reward_tilt: -cfg.w_tilt * state.tilt(),\n",
    ),
    (
        REWARD_RS,
        "self.reward_velocity + self.reward_energy\n",
        "self.reward_velocity + self.reward_energy + self.reward_tilt\n",
    ),
    # config.rs: the weight, and the version.
    _after(
        CONFIG_RS,
        '    w_alive: f64 = 2.0, "1", Range::NonNegative;\n',
        '    /// Reward weight of the body\'s tilt.\n    w_tilt: f64 = 0.0, "1", Range::NonNegative;\n',
    ),
    (CONFIG_RS, "pub const ENV_VERSION: u32 = 4;", "pub const ENV_VERSION: u32 = 5;"),
    # spaces.rs: the span, its place in the layout, its value.
    (
        SPACES_RS,
        "    };\n}\n\n/// Every span of an observation",
        '    };\n    /// The body\'s tilt.\n    pub const TILT: Span =\n        Span { name: "tilt", start: PREVIEW.end(), len: 1, unit: "rad", doc: "angle between body z and world Z" };\n}\n\n/// Every span of an observation',
    ),
    (SPACES_RS, "pub const OBS_FIELDS: [Span; 10] = [", "pub const OBS_FIELDS: [Span; 11] = ["),
    _after(SPACES_RS, "    obs::PREVIEW,\n", "    obs::TILT,\n"),
    (SPACES_RS, "pub const OBS_DIM: usize = obs::PREVIEW.end();", "pub const OBS_DIM: usize = obs::TILT.end();"),
    (
        SPACES_RS,
        "    // A finite state can lie beyond f32's range",
        "    v[obs::TILT.start] = s.tilt();\n    // A finite state can lie beyond f32's range",
    ),
]


def _apply(root: Path, edits: list[tuple[str, str, str]]) -> None:
    for name, old, new in edits:
        path = root / name
        source = path.read_text()
        assert source.count(old) == 1, f"{name}: the guide's anchor {old!r} is not there once"
        path.write_text(source.replace(old, new))


@pytest.fixture(scope="module")
def tilted(tmp_path_factory):
    """A copy of the repository with the guide's reward and observation terms, built."""
    if shutil.which("cargo") is None:
        pytest.skip("needs cargo")
    dest = tmp_path_factory.mktemp("tilted")
    _copy(dest)
    _apply(dest, TILT_EDITS)
    env = {
        **os.environ,
        "CARGO_TARGET_DIR": str(ROOT / "target" / "extending"),
        "CARGO_PROFILE_DEV_OPT_LEVEL": "1",
        "CARGO_PROFILE_DEV_DEBUG": "0",
    }
    # The core's own checks of the reward table (its docs, its sum), then the extension.
    for args in (
        ["test", "--quiet", "--locked", "-p", "flapmav-core", "--lib", "reward"],
        ["build", "--quiet", "--locked", "-p", "flapmav-py"],
    ):
        run = subprocess.run(
            ["cargo", *args, "--manifest-path", str(dest / "Cargo.toml")],
            env=env,
            capture_output=True,
            text=True,
            timeout=1800,
        )
        assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    shutil.copy(ROOT / "target" / "extending" / "debug" / "lib_core.so", dest / "flapmav_env" / "_core.abi3.so")
    return dest


def test_a_reward_term_and_an_observation_term_reach_the_envs_their_docs_and_the_version(tilted):
    out = json.loads(
        _python(
            tilted,
            """
            import json
            import gymnasium as gym
            import numpy as np
            import flapmav_env
            from flapmav_env.envs import INFO_FIELDS, docstring_tables, task_of
            from flapmav_env.envs.steps import StepBuffers

            env = gym.make("FlapMAV-Hover-v5", w_tilt=10.0, init_pitch=0.3)
            obs, _ = env.reset(seed=0)
            _, reward, _, _, info = env.step(np.zeros(5, dtype=np.float32))
            terms = [info[k] for k in ("reward_alive", "reward_position", "reward_velocity", "reward_energy", "reward_tilt")]
            try:
                task_of("FlapMAV-Hover-v4")
                old = None
            except ValueError as e:
                old = str(e)
            tables = docstring_tables()
            print(json.dumps({"obs": len(obs), "tilt": float(obs[-1]), "reward": reward, "terms": terms,
                              "info": list(INFO_FIELDS), "buffers": list(StepBuffers.zeros(2, len(obs)).info.shape),
                              "old": old, "reward_doc": "reward_tilt" in tables["reward_table"],
                              "obs_doc": "tilt" in tables["observation_table"], "arg_doc": "w_tilt" in tables["arguments_table"]}))
            """,
        )
    )
    assert out["obs"] == 36 and 0 < out["tilt"] < 0.4  # the initial pitch offset, up to 0.3 rad
    assert out["info"][4] == "reward_tilt" and out["buffers"] == [2, 12]
    assert abs(sum(out["terms"]) - out["reward"]) < 1e-12 and out["terms"][-1] < 0
    assert out["old"] and "v5" in out["old"]
    assert out["reward_doc"] and out["obs_doc"] and out["arg_doc"]
