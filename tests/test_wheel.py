"""The wheel (``make wheel``): built from this tree, it installs into a fresh virtual
environment with nothing compiled (binary packages only, at the lock's versions), and the
installed package makes and steps an environment and runs ``flapmav``."""

from __future__ import annotations

import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

SMOKE = """
import gymnasium as gym
import numpy as np
import flapmav_env
from flapmav_env.study.thesis import read_figures

assert "site-packages" in flapmav_env.__file__, flapmav_env.__file__
env = gym.make("FlapMAV-Hover-v4")
obs, _ = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
assert np.isfinite(obs).all() and np.isfinite(reward) and not terminated and info["energy_J"] > 0
envs = gym.make_vec("FlapMAV-Square-v4", num_envs=4)
obs, _ = envs.reset(seed=0)
assert obs.shape == (4, env.observation_space.shape[0])
assert len(read_figures()) > 0   # the shipped thesis figures
print("ok", flapmav_env.__version__)
"""


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    env = {**os.environ, "VIRTUAL_ENV": str(BIN.parent)}
    subprocess.run(
        [str(BIN / "maturin"), "build", "--release", "--quiet", "--out", str(out)],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
    )
    (whl,) = out.glob("flapmav-*.whl")
    return whl


def test_the_wheel_is_abi3_and_ships_the_stub_and_the_figures(wheel):
    assert "-cp310-abi3-" in wheel.name
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"flapmav_env/_core.abi3.so", "flapmav_env/_core.pyi", "flapmav_env/py.typed"} <= names
    assert {"flapmav_env/study/thesis_figures.md", "flapmav_env/replay/page.html"} <= names


def test_the_wheel_installs_without_compiling_and_runs(wheel, tmp_path):
    target = tmp_path / "venv"
    venv.create(target, with_pip=False)
    python = target / "bin" / "python"
    subprocess.run(
        [str(BIN / "uv"), "pip", "install", "--quiet", "--python", str(python), "--only-binary", ":all:"]
        + ["-c", str(ROOT / "requirements" / "demo.txt"), str(wheel)],
        check=True,
        capture_output=True,
        text=True,
    )
    r = subprocess.run([str(python), "-c", SMOKE], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("ok "), r.stderr
    r = subprocess.run([str(target / "bin" / "flapmav"), "--help"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0 and all(c in r.stdout for c in ("fly", "train", "evaluate")), r.stderr
