"""flapmav_env.benchmark.scale: the RLlib and SB3 sampling rates are measured (finite,
positive, the steps each iteration really took) and tabled. Speed itself is not tested."""

import math
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("stable_baselines3")

from flapmav_env.benchmark import scale  # noqa: E402
from flapmav_env.cli import main  # noqa: E402
from flapmav_env.learn.config import train_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["num_envs=4", "ppo.n_steps=64", "ppo.batch_size=128", "ppo.n_epochs=1"]


def test_both_trainers_are_measured_and_tabled():
    cfg = train_config(ROOT / "training" / "configs" / "hover.toml", SMALL)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = [scale.rllib(cfg, 1, iterations=2)]
    finally:
        ray.shutdown()
    rows.append(scale.sb3(cfg, iterations=2))
    for r in rows:
        assert set(r) == set(scale.COLUMNS)
        assert r["iterations"] == 2 and r["num_envs"] == 4
        assert r["steps_per_iteration"] >= 256  # 4 vehicles x 64 steps (RLlib may take a few more)
        # Rates only: finite and positive. Their order is not asserted: RLlib's sampling timer
        # is its own smoothed figure, not a share of the iteration's wall time, and on a busy
        # machine it can read below the whole iteration's rate (seen once in CI-like runs).
        assert math.isfinite(r["sampling_steps_per_s"]) and r["sampling_steps_per_s"] > 0
        assert math.isfinite(r["training_steps_per_s"]) and r["training_steps_per_s"] > 0
    table = scale.markdown(rows, cfg["env_id"])
    assert "| RLlib | 1 | 4 |" in table and "| SB3 | — | 4 | 512 |" not in table and "| SB3 | — | 4 | 256 |" in table


def test_bad_arguments_are_named(capsys):
    config = str(ROOT / "training" / "configs" / "hover.toml")
    assert main(["bench-scale", "--ppo-config", config, "--iterations", "0"]) == 2
    assert "--iterations = 0 is outside the allowed range [1, inf)" in capsys.readouterr().err
    assert main(["bench-scale", "--ppo-config", config, "--env-runners", "-1"]) == 2
    assert "--env-runners = [-1]" in capsys.readouterr().err
    assert main(["bench-scale", "--ppo-config", "nope.toml"]) == 2
    assert "--ppo-config = 'nope.toml'" in capsys.readouterr().err
