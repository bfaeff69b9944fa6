"""Sweep trainings with Ray Tune: a grid of groups (configs and their overrides) × seeds,
trained by SB3 or RLlib, on this machine or a Ray cluster; then every policy scored
together, into one table with means and confidence intervals over the seeds.

    python training/tune_sweep.py training/sweeps/study.toml --out training/policies/study
    python training/tune_sweep.py SWEEP --out DIR --resume          # after an interruption
    python training/tune_sweep.py SWEEP --out DIR --address auto    # on a running cluster

- A sweep file (training/sweeps/*.toml) names the ``trainer`` ("sb3": training/train_ppo.py,
  or "rllib": training/train_rllib.py, with ``env_runners`` Ray actors each), the ``seeds``,
  ``overrides`` for every run, and ``[[group]]`` tables: a config of training/configs/, a
  ``grid`` of override keys to lists of values (reward weights, the actuation, vehicle
  parameters: any ``--set`` key), and a ``trainer`` (and ``env_runners``) of its own if it
  differs from the file's. Each point of a grid is a group, named by the group's ``name``
  template (``"mim_w{env.w_energy}"``).
- Each (group, seed) is a Tune trial, in seed order (every group's seed 0 first), as many at
  a time as the cluster's CPUs allow: one CPU per SB3 trial, 1 + ``env_runners`` per RLlib one.
- Every checkpoint of a run is reported to Tune (``storage`` / ``name``), so ``--resume``
  restores the experiment: finished trials are not rerun, an interrupted one continues from
  its last checkpoint.
- Each finished run's policy goes to ``<out>/<group>/seed<S>/`` (what ``flapmav evaluate``
  reads), and ``<out>/study.json`` records the groups (with their trainers), seeds and wall time.
- Then, unless ``--no-evaluate``, every policy and the baselines are scored on every
  maneuver (:func:`flapmav_env.evaluation.evaluate`) into ``--results`` (default
  ``<out>/evaluation``): ``evaluation.md``, the table of means and 95 % intervals over seeds,
  with ``pareto.md`` and ``actuation.md``.

Requires the ``train`` and ``scale`` extras. On a cluster, ``--storage`` must be a path every
node sees (a shared file system, or a ``s3://``-style URI), and flapmav must be installed on
every node (README, "Scale out").
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import shutil
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flapmav_env.config import ppo_config

HERE = Path(__file__).resolve().parent
TRAINERS = ("sb3", "rllib")
#: What a finished run leaves for evaluation, per trainer.
SAVED = {"sb3": ("model.zip", "vecnormalize.json", "train_meta.json", "progress.csv"), "rllib": ("checkpoint", "train_meta.json", "progress.csv")}


@dataclass(frozen=True)
class Group:
    """Runs trained alike but for their seed."""

    name: str
    config: str  # a file of training/configs/
    overrides: tuple[str, ...]
    trainer: str = "sb3"
    env_runners: int = 0  # RLlib's remote env runners per run


@dataclass(frozen=True)
class Sweep:
    seeds: tuple[int, ...]
    groups: tuple[Group, ...]


def _trainer(where: str, table: dict[str, Any], default: tuple[str, int]) -> tuple[str, int]:
    trainer = table.get("trainer", default[0])
    if trainer not in TRAINERS:
        raise ValueError(f"{where}: trainer = {trainer!r} is not one of {', '.join(TRAINERS)}")
    env_runners = table.get("env_runners", default[1] if trainer == default[0] else 0)
    if not isinstance(env_runners, int) or env_runners < 0:
        raise ValueError(f"{where}: env_runners = {env_runners!r} must be a whole number >= 0")
    if trainer == "sb3" and env_runners:
        raise ValueError(f"{where}: env_runners = {env_runners} is RLlib's; trainer = 'sb3'")
    return trainer, env_runners


def _value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def load_sweep(path: Path) -> Sweep:
    """A sweep file (see the module docs), or the reason it is not one."""
    raw = tomllib.loads(Path(path).read_text())
    unknown = sorted(set(raw) - {"trainer", "seeds", "overrides", "group", "env_runners"})
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {', '.join(unknown)} (trainer, seeds, overrides, env_runners, [[group]])")
    default = _trainer(str(path), raw, ("sb3", 0))
    seeds = tuple(raw.get("seeds", [0]))
    if not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
        raise ValueError(f"{path}: seeds = {list(seeds)} must be whole numbers >= 0")
    common = tuple(raw.get("overrides", []))
    groups = []
    for i, g in enumerate(raw.get("group", [])):
        if "config" not in g or not (HERE / "configs" / g["config"]).exists():
            raise ValueError(f"{path}: group {i + 1}: config = {g.get('config')!r} is not a file of {HERE / 'configs'}")
        trainer = _trainer(f"{path}: group {i + 1}", g, default)
        grid = g.get("grid", {})
        keys = list(grid)
        for values in itertools.product(*(grid[k] for k in keys)):
            point = dict(zip(keys, values))
            name = g.get("name", Path(g["config"]).stem + "".join(f"_{k.split('.')[-1]}{_value(v)}" for k, v in point.items()))
            for k, v in point.items():
                name = name.replace("{" + k + "}", _value(v))
            overrides = (*(f"{k}={json.dumps(v)}" for k, v in point.items()), *g.get("overrides", []), *common)
            groups.append(Group(name, g["config"], overrides, *trainer))
    if not groups:
        raise ValueError(f"{path}: no [[group]]")
    names = [g.name for g in groups]
    if len(set(names)) < len(names):
        raise ValueError(f"{path}: group names {names} repeat: give each [[group]] a name template with its grid keys")
    for g in groups:
        ppo_config(HERE / "configs" / g.config, g.overrides)  # every override is a valid config
    return Sweep(seeds, tuple(groups))


def trial(settings: dict[str, Any]) -> None:
    """One Tune trial: a run of ``settings["group"]`` with ``settings["seed"]``, by the
    group's trainer, reporting every checkpoint; resumes from Tune's checkpoint if any."""
    import ray
    from ray import tune

    settings = _unwrap(settings)
    group = Group(**settings["group"])
    cfg = ppo_config(HERE / "configs" / group.config, group.overrides)
    if settings.get("timesteps"):
        cfg["total_timesteps"] = settings["timesteps"]
    run = Path(tempfile.mkdtemp(prefix="flapmav-trial-"))
    start = tune.get_checkpoint()
    if start is not None:
        start.to_directory(str(run))
    node = ray.get_runtime_context().get_node_id()

    def report(steps: int, rows: list[dict[str, str]], final: dict[str, Any] | None = None) -> None:
        from train_ppo import _write_progress

        stage = Path(tempfile.mkdtemp(prefix="flapmav-ckpt-"))
        _write_progress(stage / "progress.csv", rows)
        if final is not None:
            for f in SAVED[group.trainer]:
                if (run / f).is_dir():
                    shutil.copytree(run / f, stage / f)
                else:
                    shutil.copy2(run / f, stage / f)
        elif group.trainer == "sb3":
            from train_ppo import latest_checkpoint

            found = latest_checkpoint(run)
            assert found is not None
            (stage / "checkpoints").mkdir()
            for saved in found:
                shutil.copy2(saved, stage / "checkpoints" / saved.name)
        else:
            shutil.copytree(run / "checkpoint", stage / "checkpoint")
        last = rows[-1] if rows else {}
        metrics = {"timesteps": steps, "ep_rew_mean": float(last.get("rollout/ep_rew_mean") or "nan"), "node_id": node, "done": final is not None}
        if final is not None and "env_runner_nodes" in final:
            metrics["env_runner_nodes"] = final["env_runner_nodes"]
        tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(str(stage)))
        shutil.rmtree(stage, ignore_errors=True)

    if group.trainer == "sb3":
        import train_ppo

        meta = train_ppo.train(cfg, settings["seed"], run, start is not None, progress=False, on_checkpoint=report)
    else:
        import train_rllib

        meta = train_rllib.train(cfg, settings["seed"], run, start is not None, group.env_runners, progress=False, on_checkpoint=report)
    from train_ppo import _progress_rows

    report(meta["timesteps"], _progress_rows(run / "progress.csv", None), final=meta)
    shutil.rmtree(run, ignore_errors=True)


def trainable() -> Any:
    """The Tune trainable: :func:`trial`, with its resources from its group."""
    from ray import tune

    def resources(settings: dict[str, Any]) -> Any:  # the trial, then one CPU per env runner
        return tune.PlacementGroupFactory([{"CPU": 1}] * (1 + _unwrap(settings)["group"]["env_runners"]))

    return tune.with_resources(trial, resources)


def run_sweep(
    sweep: Sweep, out: Path, storage: Path | str, name: str, resume: bool, timesteps: int | None = None, max_concurrent: int = 0
) -> list[Any]:
    """Runs (or resumes) the sweep's Tune experiment and copies each finished run's policy
    into ``out``; returns Tune's results (one per trial). Ray must be initialised."""
    from ray import tune

    path = f"{storage}/{name}"
    if resume:
        if not tune.Tuner.can_restore(path):
            raise ValueError(f"--resume: no Tune experiment to restore at {path}")
        tuner = tune.Tuner.restore(path, trainable(), resume_errored=True)
    else:
        if tune.Tuner.can_restore(path):
            raise ValueError(f"a Tune experiment exists at {path}: pass --resume to continue it, or another --name")
        runs = [
            {"group": g.__dict__ | {"overrides": list(g.overrides)}, "seed": s, "timesteps": timesteps}
            for s in sweep.seeds
            for g in sweep.groups
        ]
        tuner = tune.Tuner(
            trainable(),
            param_space={"run": tune.grid_search(runs)},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=max_concurrent or None, trial_name_creator=_trial_name, trial_dirname_creator=_trial_name
            ),
            run_config=tune.RunConfig(
                name=name,
                storage_path=str(storage),
                checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
                verbose=1,
            ),
        )
    grid = tuner.fit()
    results = [grid[i] for i in range(len(grid))]
    for r in results:
        if r.error is None and r.checkpoint is not None and (r.metrics or {}).get("done"):
            settings = _unwrap(r.config or {})
            dest = out / settings["group"]["name"] / f"seed{settings['seed']}"
            shutil.rmtree(dest, ignore_errors=True)
            r.checkpoint.to_directory(str(dest))
    return results


def _unwrap(settings: dict[str, Any]) -> dict[str, Any]:
    return settings["run"] if "run" in settings else settings


def _trial_name(t: Any) -> str:
    run = _unwrap(t.config)
    return f"{run['group']['name']}_seed{run['seed']}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path, help="a sweep file (training/sweeps/*.toml)")
    parser.add_argument("--out", type=Path, required=True, help="where the finished policies go")
    parser.add_argument("--storage", type=Path, default=HERE / "runs" / "tune", help="Tune's experiment storage (shared by every node)")
    parser.add_argument("--name", help="the Tune experiment's name (default: the sweep file's)")
    parser.add_argument("--resume", action="store_true", help="restore the interrupted experiment; finished trials are kept")
    parser.add_argument("--address", help="a running Ray cluster to join (auto, or host:port); default: start a local one")
    parser.add_argument("--timesteps", type=int, help="override every run's total_timesteps (for a quick look)")
    parser.add_argument("--max-concurrent", type=int, default=0, help="trials at a time (default: as many as the CPUs allow)")
    parser.add_argument("--results", type=Path, help="the evaluation's tables (default: <out>/evaluation)")
    parser.add_argument("--no-evaluate", action="store_true", help="train only")
    parser.add_argument("--tasks", nargs="+", help="evaluate on these maneuvers only (default: all)")
    parser.add_argument("--eval-seeds", type=int, nargs="+", help="the evaluation's episode seeds (default: flapmav_env.evaluation.EVAL_SEEDS)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep)
    except ValueError as e:
        parser.error(str(e))
    if args.max_concurrent < 0:
        parser.error(f"--max-concurrent = {args.max_concurrent} must be >= 0 (0: as the CPUs allow)")
    if args.timesteps is not None and args.timesteps < 1:
        parser.error(f"--timesteps = {args.timesteps} must be at least 1")
    from flapmav_env.evaluation import MANEUVER_TASKS

    unknown = sorted(set(args.tasks or ()) - set(MANEUVER_TASKS))
    if unknown:
        parser.error(f"--tasks {' '.join(unknown)}: not maneuvers ({', '.join(MANEUVER_TASKS)})")
    import ray

    # The trials import the trainers, training/'s scripts, on every node.
    path = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p)
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"PYTHONPATH": path}})
    t0 = time.time()
    try:
        results = run_sweep(sweep, args.out, args.storage.resolve(), args.name or args.sweep.stem, args.resume, args.timesteps, args.max_concurrent)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    finally:
        ray.shutdown()
    wall = time.time() - t0
    failed = [_unwrap(r.config) for r in results if r.error is not None]
    record = args.out / "study.json"
    before = json.loads(record.read_text()) if record.exists() and args.resume else {"wall_time_s": 0.0}
    study = {
        "groups": {g.name: {"config": g.config, "overrides": list(g.overrides), "trainer": g.trainer} for g in sweep.groups},
        "seeds": list(sweep.seeds),
        "sweep": args.sweep.name,
        "wall_time_s": before["wall_time_s"] + wall,
        "runs_trained": len(results) - len(failed),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps(study, indent=2) + "\n")
    print(f"{len(results) - len(failed)} of {len(results)} runs done in {wall / 60:.1f} min; policies in {args.out}")
    for f in failed:
        print(f"FAILED: {f['group']['name']} seed {f['seed']} (see Tune's log in {args.storage})")
    if failed:
        return 1
    if not args.no_evaluate:
        from flapmav_env.evaluation import EVAL_SEEDS, MANEUVER_TASKS, evaluate

        results_dir = args.results or args.out / "evaluation"
        tasks = tuple(args.tasks or MANEUVER_TASKS)
        evaluate([args.out], args.eval_seeds or EVAL_SEEDS, out=results_dir, tasks=tasks, progress=not args.quiet, side_by_side=tasks[0])
        print(f"wrote the combined table {results_dir / 'evaluation.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
