"""flapmav_env.benchmark.training: the cases file, a run timed in its own process, the
table and the picture (correctness only: no timing is asserted)."""

import pytest

pytest.importorskip("stable_baselines3")

from flapmav_env.benchmark import training  # noqa: E402
from flapmav_env.plots.training import plot_training  # noqa: E402

CONFIG = """env_id = "FlapMAV-Hover-v4"
num_envs = 4
[env]
duration_s = 1.0
[ppo]
n_steps = 32
batch_size = 64
n_epochs = 1
[eval]
seeds = [7]
"""


@pytest.fixture
def cases_file(tmp_path):
    (tmp_path / "c.toml").write_text(CONFIG)
    path = tmp_path / "cases.toml"
    path.write_text(
        'seeds = [3]\ntimesteps = 256\neval_every = 128\n[[case]]\nlabel = "ppo tiny"\nalgo = "ppo"\nconfig = "c.toml"\n'
    )
    return path


def test_a_cases_file_gives_its_cases_with_the_defaults(cases_file):
    (case,) = training.cases_of(cases_file)
    assert (case.label, case.algo, case.task, case.seeds, case.timesteps, case.eval_every) == (
        "ppo tiny", "ppo", "Hover", (3,), 256, 128,
    )  # fmt: skip
    assert case.budget_s == training.CASE_KEYS["budget_s"] and case.config == cases_file.parent / "c.toml"


@pytest.mark.parametrize(
    "extra, message",
    [
        ("seeds = []\n", r"case 1: seeds = \[\] must be a non-empty list"),
        ("budget_s = 0\n", "case 1: budget_s = 0 is outside the allowed range: whole numbers >= 1"),
        ("colour = 3\n", "case 1: unknown key 'colour'"),
        ("a2c", "algo = 'a2c' is not one of"),
    ],
)
def test_a_bad_case_is_named(cases_file, extra, message):
    text = cases_file.read_text()
    cases_file.write_text(text.replace('"ppo"', '"a2c"') if extra == "a2c" else text + extra)
    with pytest.raises(ValueError, match=message):
        training.cases_of(cases_file)


def test_a_run_is_timed_in_its_own_process(cases_file, tmp_path):
    (case,) = training.cases_of(cases_file)
    row, curve = training.run_case(case, 3, tmp_path / "run")
    assert set(row) == set(training.COLUMNS)
    assert row["steps"] == 256 and not row["reached"] and not row["stopped"] and row["time_to_mim_s"] is None
    shares = [row[k] for k in ("startup_share", "env_share", "eval_share", "learner_share")]
    assert all(0 < s < 1 for s in shares) and sum(shares) == pytest.approx(1.0)
    assert [c["steps"] for c in curve] == [132, 256] and all(c["learner"] == "ppo tiny" for c in curve)
    assert 0 < row["mim_rms_error_m"] < row["best_rms_error_m"]


def test_a_run_past_its_budget_is_stopped_and_reported(cases_file, tmp_path, monkeypatch):
    monkeypatch.setattr(training, "KILL_AFTER_S", 0.0)
    (case,) = training.cases_of(cases_file)
    row, curve = training.run_case(training.Case(**{**case.__dict__, "budget_s": 0.5}), 3, tmp_path / "run")
    assert row["stopped"] and not row["reached"] and curve == [] and row["learner_share"] is None


def rows_of(times):
    """Rows of two learners: times per seed (None: did not reach)."""
    out = []
    for name, seeds in times.items():
        for seed, t in enumerate(seeds):
            out.append(
                dict.fromkeys(training.COLUMNS)
                | {
                    "learner": name,
                    "task": "Hover",
                    "seed": seed,
                    "reached": t is not None,
                    "time_to_mim_s": t,
                    "steps_to_mim": 1000 if t else None,
                    "steps": 2000,
                    "wall_s": 70.0,
                    "steps_per_s": 5000.0,
                    "startup_share": 0.1,
                    "env_share": 0.1,
                    "eval_share": 0.05,
                    "learner_share": 0.75,
                    "best_rms_error_m": 0.006,
                    "best_energy_J": 2.2,
                    "mim_rms_error_m": 0.007,
                    "mim_energy_J": 2.21,
                    "stopped": False,
                }  # fmt: skip
            )
    return out


def test_the_table_gives_a_mean_only_where_every_seed_reached_and_names_the_target():
    rows = rows_of({"fast": [50.0, 70.0], "slow": [40.0, None]})
    text = training.markdown(rows, "a machine", 60.0)
    assert "| fast | Hover | 2 | 2/2 | 60.0 | 50.0 / 70.0 | 1,000 |" in text
    assert "| slow | Hover | 2 | 1/2 | – | 40.0 / – |" in text
    assert "| Hover: time-to-MIM ≤ 60 s, mean over every seed | fast: 60.0 s (2 seeds) | yes |" in text
    assert "fast: 60.0 s (2 seeds) | yes" not in training.markdown(rows, "a machine", 59.0)


def test_the_picture_is_drawn(tmp_path):
    rows = rows_of({"fast": [50.0], "slow": [None]})
    curves = [
        {
            "learner": "fast",
            "task": "Hover",
            "seed": 0,
            "steps": s,
            "wall_s": t,
            "rms_error_m": e,
            "energy_J": 2.2,
            "reached": False,
        }
        for s, t, e in ((1000, 10.0, 0.05), (2000, 50.0, 0.006))
    ]
    path = plot_training(curves, rows, tmp_path / "t.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
