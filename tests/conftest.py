import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# tests/reference.py is imported as a plain module by the parity tests.
sys.path.insert(0, str(Path(__file__).parent))

ROOT = Path(__file__).resolve().parents[1]


def pytest_report_header(config):
    """Which libraries this run tests: the lock's (make test) or others (make test-latest)."""
    import re

    from flapmav_env.study.tables import NUMERIC_LIBRARIES, library_versions

    found = library_versions(NUMERIC_LIBRARIES.values())
    pins = dict(re.findall(r"^([\w.-]+)==(\S+)", (ROOT / "requirements" / "test.txt").read_text(), re.M))
    differ = [f"{k} {v} (lock {pins.get(k, 'none')})" for k, v in found.items() if pins.get(k, v) != v]
    missing = [k for k in NUMERIC_LIBRARIES.values() if k not in found]
    said = "the versions of requirements/test.txt" if not differ else "not the lock's: " + ", ".join(differ)
    return [
        f"libraries: {', '.join(f'{k} {v}' for k, v in found.items())}",
        f"  {said}" + (f"; not installed: {', '.join(missing)}" if missing else ""),
    ]


@pytest.fixture
def perturbed_states():
    """``perturbed_states(n, seed=0)``: n hover states of the vehicle, perturbed at random."""
    from flapmav_env import _core

    def make(n, seed=0):
        at = {f["name"]: slice(f["start"], f["start"] + f["len"]) for f in _core.STATE_FIELDS}
        rng = np.random.default_rng(seed)
        s = np.tile(_core.hover_start(), (n, 1))
        s[:, at["position_m"]] += rng.normal(0, 0.01, (n, 3))
        s[:, at["velocity_mps"]] += rng.normal(0, 0.05, (n, 3))
        s[:, at["rates"]] += rng.normal(0, 0.2, (n, 3))
        s[:, [at["wing_r"].start, at["wing_l"].start]] += rng.normal(0, 0.05, (n, 2))  # each wing's pitch
        return s

    return make


@pytest.fixture
def run_train():
    """``run_train(out, timesteps, *extra)``: a short PPO run of training/train_ppo.py on Hover."""

    def run(out, timesteps, *extra):
        cmd = [
            sys.executable,
            str(ROOT / "training" / "train_ppo.py"),
            "--config",
            str(ROOT / "training" / "configs" / "hover.toml"),
            "--out",
            str(out),
            "--timesteps",
            str(timesteps),
            "--num-envs",
            "4",
            "--seed",
            "3",
            "--quiet",
            "--set",
            "ppo.n_steps=128",
            "--set",
            "ppo.batch_size=256",
            "--set",
            "ppo.n_epochs=2",
            "--set",
            "checkpoint_every=1024",
            *extra,
        ]
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr[-3000:]
        return r

    return run
