"""Sweep trainings with Ray Tune: a grid of groups (configs and their overrides) × seeds,
trained by SB3 or RLlib, on this machine or a Ray cluster; then every policy scored
together, into one table with means and confidence intervals over the seeds.

    python training/tune_sweep.py training/sweeps/study.toml --out training/policies/study
    python training/tune_sweep.py SWEEP --out DIR --resume          # after an interruption
    python training/tune_sweep.py SWEEP --out DIR --address auto    # on a running cluster
    python training/tune_sweep.py SWEEP --out DIR --groups NAME ...  # train only these groups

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
- A checkpoint is deleted only once the experiment state on storage (what ``--resume``
  reads) names a newer one of its trial, so a kill at any instant leaves a state that names
  checkpoints which exist (:func:`keeper`); Tune itself deletes none. At the end each trial
  keeps its last one. The driver saves the state every ``TUNE_GLOBAL_CHECKPOINT_S`` seconds
  (:data:`STATE_PERIOD_S` unless set): a kill loses what the last save does not hold.
- Each finished run's policy goes to ``<out>/<group>/seed<S>/`` (what ``flapmav evaluate``
  reads), and ``<out>/study.json`` records the groups (with their trainers), seeds and wall time.
  ``--groups`` trains only the groups named (new groups added to a sweep whose other policies
  exist); ``study.json`` still records every group of the sweep, and the wall time adds up.
- Then, unless ``--no-evaluate``, every policy and the baselines are scored on every
  maneuver (:func:`flapmav_env.study.evaluation.evaluate`) into ``--results`` (default
  ``<out>/evaluation``): ``evaluation.md``, the table of means and 95 % intervals over seeds,
  with ``pareto.md`` and ``actuation.md``.

Requires the ``train`` and ``scale`` extras. On a cluster, ``--storage`` must be a path every
node sees (a shared file system, or a ``s3://``-style URI), and flapmav must be installed on
every node (docs/guides/scale.md).

A test seam: ``FLAPMAV_TUNE_KILL_AT=STAGE:TRIAL[:N|:last][+SECONDS]`` SIGKILLs the sweep's
whole process group at STAGE of the Nth checkpoint (default 1) that trial TRIAL reports in
this run, or of its last (its finished run's), or SECONDS (< 60) after it, so a test kills
at the instant it means rather than at a time (tests/training/test_tune_sweep.py,
training/tune_kill_points.py). The stages, in order: ``started`` (the trial's function
began, its checkpoint restored), ``staged`` (the checkpoint written to a local folder),
``reported`` (``tune.report`` returned: the checkpoint is on storage, its result on its way
to the driver; not for the last, whose report Tune never lets return), ``result`` (the
driver has the result), ``registered`` (Tune has registered the checkpoint: with
``num_to_keep=1`` it deleted the previous one here), ``pruned`` (:func:`keeper` has
deleted what the state on storage no longer names), ``persisted`` (the state on storage
names the checkpoint) and ``complete`` (the trial finished). Only for a local sweep that
leads its own session (``setsid``, ``start_new_session=True``): the kill takes the
session's process group.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import time
import tomllib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flapmav_env.learn.config import train_config

HERE = Path(__file__).resolve().parent
TRAINERS = ("sb3", "rllib")
#: What a finished run leaves for evaluation, per trainer.
SAVED = {
    "sb3": ("model.zip", "vecnormalize.json", "train_meta.json", "progress.csv"),
    "rllib": ("checkpoint", "train_meta.json", "progress.csv"),
}
#: How often (s) the driver saves Tune's experiment state, unless ``TUNE_GLOBAL_CHECKPOINT_S``
#: says otherwise. Tune's own default ("auto") is every 10 s or more, and a kill loses what
#: the last save does not hold: a finished trial not yet marked so is rerun from its last
#: checkpoint the state names. (Tune also saved after every checkpoint with ``num_to_keep``
#: set, but only after deleting the older one: see :func:`keeper`.)
STATE_PERIOD_S = 1.0
#: The test seam's variable and its stages, in the order a checkpoint passes them.
KILL_AT = "FLAPMAV_TUNE_KILL_AT"
KILL_STAGES = ("started", "staged", "reported", "result", "registered", "pruned", "persisted", "complete")
_CHECKPOINT_DIR = re.compile(r"checkpoint_(\d+)")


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
        raise ValueError(
            f"{path}: unknown key(s) {', '.join(unknown)} (trainer, seeds, overrides, env_runners, [[group]])"
        )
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
            name = g.get(
                "name", Path(g["config"]).stem + "".join(f"_{k.split('.')[-1]}{_value(v)}" for k, v in point.items())
            )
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
        train_config(HERE / "configs" / g.config, g.overrides)  # every override is a valid config
    return Sweep(seeds, tuple(groups))


@dataclass(frozen=True)
class KillPoint:
    """Where the test seam kills: at ``stage`` of the ``n``-th checkpoint ``trial`` reports in
    this run, or of its last one (its finished run's) if ``n`` is 0 (``last``), ``delay_s``
    seconds after it. (``started`` and ``complete`` come once a run: ``n`` is 1.)"""

    stage: str
    trial: str
    n: int = 1
    delay_s: float = 0.0

    @classmethod
    def parse(cls, text: str) -> KillPoint:
        """``STAGE:TRIAL[:N|:last][+SECONDS]``, or the reason it is not one."""
        spec, _, delay = text.partition("+")
        parts = spec.split(":")
        if len(parts) not in (2, 3) or parts[0] not in KILL_STAGES or not parts[1]:
            raise ValueError(
                f"{KILL_AT}={text!r}: not STAGE:TRIAL[:N|:last][+SECONDS] with STAGE one of {', '.join(KILL_STAGES)}"
            )
        stage, trial, n = (*parts, "1") if len(parts) == 2 else parts
        try:
            at = cls(stage, trial, 0 if n == "last" else int(n), float(delay) if delay else 0.0)
        except ValueError:
            raise ValueError(f"{KILL_AT}={text!r}: N must be a whole number or 'last', SECONDS a number") from None
        if at.n < 1 and n != "last":
            raise ValueError(f"{KILL_AT}={text!r}: N = {n} must be a whole number >= 1 or 'last'")
        if not 0 <= at.delay_s < 60:
            raise ValueError(f"{KILL_AT}={text!r}: SECONDS = {delay} must be in [0, 60)")
        return at

    def __str__(self) -> str:
        return f"{self.stage}:{self.trial}:{self.n or 'last'}" + (f"+{self.delay_s:g}" if self.delay_s else "")

    def at(self, stage: str, trial: str, n: int = 1, last: bool = False) -> bool:
        """Whether this is the point: ``stage`` of ``trial``'s ``n``-th checkpoint (``last``: its final one)."""
        return (self.stage, self.trial) == (stage, trial) and (self.n == n or (self.n == 0 and last))


def kill_point() -> KillPoint | None:
    """The test seam's kill point (``FLAPMAV_TUNE_KILL_AT``), if set."""
    text = os.environ.get(KILL_AT)
    return KillPoint.parse(text) if text else None


def _kill_sweep() -> None:
    """SIGKILL to the sweep's process group, then to this process: the driver leads its
    session (main checks) and Ray's processes are in it, but a Ray worker (a trial) has a
    process group of its own, so this one kills the driver's by the session's id."""
    os.killpg(os.getsid(0), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


#: The seam's delayed kill: a process of its own, as the trial that starts it may end first,
#: and Ray ends a finished worker's children and process group with it; so it forks once
#: more and its parent exits, in a session of its own. It gives up if the sweep's process
#: group ends before the deadline.
_KILL_LATER = (
    "import os, signal, sys, time\n"
    "if os.fork():\n"
    "    sys.exit(0)\n"
    "deadline, group = float(sys.argv[1]), int(sys.argv[2])\n"
    "while time.time() < deadline:\n"
    "    try:\n"
    "        os.killpg(group, 0)\n"
    "    except ProcessLookupError:\n"
    "        sys.exit(0)\n"
    "    time.sleep(0.01)\n"
    "os.killpg(group, signal.SIGKILL)\n"
)


def _reached(stage: str, trial: str, n: int = 1, last: bool = False) -> None:
    """The test seam: kills the sweep if it is to die here (see the module docs)."""
    at = kill_point()
    if at is None or not at.at(stage, trial, n, last):
        return
    if at.delay_s:
        import subprocess

        subprocess.run(
            [sys.executable, "-c", _KILL_LATER, repr(time.time() + at.delay_s), str(os.getsid(0))],
            start_new_session=True,
            check=True,
        )
    else:
        _kill_sweep()


@dataclass(frozen=True)
class Persisted:
    """A trial as the experiment state on storage has it: what ``--resume`` starts from."""

    checkpoint: str | None  # the folder (checkpoint_NNNNNN) it would be restored from, if any
    status: str  # Tune's: PENDING, RUNNING, PAUSED, TERMINATED or ERROR


def persisted_trials(fs: Any, experiment: str) -> dict[str, Persisted] | None:
    """Each trial (by its folder) as the newest experiment state on storage has it; None if
    there is no state, or it cannot be read whole (the driver is writing it: ask again
    later). Read as Ray 2.61's ``TuneController.resume`` reads it
    (ray/tune/execution/tune_controller.py): the newest ``experiment_state-*.json``, and each
    trial's latest checkpoint."""
    from ray.tune.execution.experiment_state import _find_newest_experiment_checkpoint
    from ray.tune.experiment.trial import Trial
    from ray.tune.utils.serialization import _loads_with_cloudpickle

    newest = _find_newest_experiment_checkpoint(experiment, fs=fs)
    if newest is None:
        return None
    try:
        with fs.open_input_stream(newest) as f:
            state = _loads_with_cloudpickle(f.readall())
    except (OSError, ValueError):
        return None
    trials = {}
    for trial_state, run_state in state["trial_data"]:
        t = Trial.from_json_state(trial_state, stub=True)
        t.restore_run_metadata(run_state)
        assert t.storage is not None  # a trial of a run with storage has it
        trials[str(t.storage.trial_dir_name)] = Persisted(
            Path(t.checkpoint.path).name if t.checkpoint is not None else None, t.status
        )
    return trials


def checkpoint_index(folder: str | None) -> int:
    """The number of Tune's checkpoint folder ``checkpoint_NNNNNN``; -1 for none."""
    m = _CHECKPOINT_DIR.fullmatch(folder or "")
    return int(m.group(1)) if m else -1


def prune_checkpoints(
    fs: Any, experiment: str, trials: dict[str, Persisted] | None, orphans: bool = False
) -> list[str]:
    """Deletes each trial's checkpoints older than the one the state on storage names
    (``trials``: :func:`persisted_trials`), never that one or newer ones, which a state
    saved later may name. With ``orphans`` (before a resume, when nothing runs), the newer
    ones go too, and all of a trial that names none: a killed run's, which the resumed trial
    would write its next checkpoints into, file by file over theirs. Returns the deleted
    folders."""
    import pyarrow.fs

    deleted = []
    for trial_dir, persisted in (trials or {}).items():
        keep = checkpoint_index(persisted.checkpoint)
        for info in fs.get_file_info(pyarrow.fs.FileSelector(f"{experiment}/{trial_dir}", allow_not_found=True)):
            index = checkpoint_index(info.base_name)
            if (
                info.type == pyarrow.fs.FileType.Directory
                and index >= 0
                and index != keep
                and (index < keep or orphans)
            ):
                try:
                    fs.delete_dir(info.path)
                except OSError as e:  # left for the next pruning: not worth stopping a sweep for
                    print(f"could not delete the old checkpoint {info.path}: {e}", file=sys.stderr)
                    continue
                deleted.append(info.path)
    return deleted


def storage_filesystem(storage: str) -> tuple[Any, str]:
    """Tune's storage for ``storage``, a local path or a URI: the file system and the path in
    it. A local one writes every file whole, under a hidden name renamed into place when it
    is closed. Ray writes the experiment state (and every file it keeps) straight over the
    old one (``_upload_to_fs_path``, ``pyarrow.fs.copy_files``:
    ray/train/_internal/storage.py), from a background thread of the driver, so a kill
    during that upload left it empty or cut, and no resume could read it. (An object
    store's, ``s3://``, objects are written whole already: its file system is pyarrow's.)"""
    import io
    import uuid

    import pyarrow
    import pyarrow.fs

    if "://" in storage:
        return pyarrow.fs.FileSystem.from_uri(storage)

    class Whole(io.FileIO):
        """A file written under a hidden name, renamed to ``path`` when closed."""

        def __init__(self, path: str) -> None:
            folder, name = os.path.split(path)
            self.path, self.part = path, os.path.join(folder, f".{name}.{uuid.uuid4().hex[:12]}.partial")
            super().__init__(os.open(self.part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), "wb")

        def close(self) -> None:
            if not self.closed:
                super().close()
                os.replace(self.part, self.path)

    class WholeFiles(pyarrow.fs.FileSystemHandler):  # type: ignore[misc]
        """The local file system, but files are written whole (:class:`Whole`)."""

        local = pyarrow.fs.LocalFileSystem()

        def __eq__(self, other: object) -> bool:
            return type(other).__name__ == type(self).__name__

        def get_type_name(self) -> str:
            return "local-whole-files"

        def normalize_path(self, path: str) -> str:
            return str(self.local.normalize_path(path))

        def get_file_info(self, paths: list[str]) -> Any:
            return self.local.get_file_info(paths)

        def get_file_info_selector(self, selector: Any) -> Any:
            return self.local.get_file_info(selector)

        def create_dir(self, path: str, recursive: bool) -> None:
            self.local.create_dir(path, recursive=recursive)

        def delete_dir(self, path: str) -> None:
            self.local.delete_dir(path)

        def delete_dir_contents(self, path: str, missing_dir_ok: bool = False) -> None:
            self.local.delete_dir_contents(path, missing_dir_ok=missing_dir_ok)

        def delete_root_dir_contents(self) -> None:
            raise OSError("refusing to empty the root folder")

        def delete_file(self, path: str) -> None:
            self.local.delete_file(path)

        def move(self, src: str, dest: str) -> None:
            self.local.move(src, dest)

        def copy_file(self, src: str, dest: str) -> None:
            with open(src, "rb") as fh, Whole(dest) as out:
                shutil.copyfileobj(fh, out)

        def open_input_stream(self, path: str) -> Any:
            return self.local.open_input_stream(path)

        def open_input_file(self, path: str) -> Any:
            return self.local.open_input_file(path)

        def open_output_stream(self, path: str, metadata: Any) -> Any:
            return pyarrow.PythonFile(Whole(path), mode="w")

        def open_append_stream(self, path: str, metadata: Any) -> Any:
            return self.local.open_append_stream(path, metadata=metadata)

    return pyarrow.fs.PyFileSystem(WholeFiles()), os.path.abspath(storage)


def keeper() -> Any:
    """The sweep's Tune callback, which keeps every checkpoint ``--resume`` may need.

    Tune's own ``CheckpointConfig(num_to_keep=K)`` deletes a trial's older checkpoint as
    soon as it registers a new one (``_CheckpointManager.register_checkpoint``,
    ray/train/_internal/checkpoint_manager.py), and only then flags the experiment state to
    be saved (``on_trial_checkpoint``, ray/tune/execution/experiment_state.py), which the
    driver does at the end of that step, uploading it in a background thread. Until that
    upload completes, the state on storage names the deleted checkpoint, and a resume fails
    ("Could not recover from checkpoint as it does not exist on storage anymore"). So the
    sweep keeps every checkpoint in Tune (``num_to_keep=None``) and this deletes, after
    each registration, only the checkpoints older than the one the state *on storage*
    names. It also carries the test seam's driver-side stages."""
    from ray import tune

    class Keeper(tune.Callback):  # type: ignore[misc]
        def __init__(self) -> None:
            self.results: Counter[str] = Counter()
            self.saves: Counter[str] = Counter()
            self.persisting: tuple[Any, str, int, bool] | None = None  # the seam's (trial, checkpoint, n, last)

        def on_trial_result(
            self, iteration: int, trials: list[Any], trial: Any, result: dict[str, Any], **info: Any
        ) -> None:
            self.results[str(trial)] += 1
            _reached("result", str(trial), self.results[str(trial)], bool(result.get("done")))

        def on_trial_save(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
            name, storage, last = str(trial), trial.storage, bool(trial.last_result.get("done"))
            self.saves[name] += 1
            _reached("registered", name, self.saves[name], last)
            prune_checkpoints(
                storage.storage_filesystem,
                storage.experiment_fs_path,
                persisted_trials(storage.storage_filesystem, storage.experiment_fs_path),
            )
            _reached("pruned", name, self.saves[name], last)
            at = kill_point()
            if at is not None and at.at("persisted", name, self.saves[name], last) and trial.checkpoint is not None:
                self.persisting = (trial, Path(trial.checkpoint.path).name, self.saves[name], last)

        def on_step_end(self, iteration: int, trials: list[Any], **info: Any) -> None:
            if self.persisting is None:
                return
            trial, folder, n, last = self.persisting
            persisted = (
                persisted_trials(trial.storage.storage_filesystem, trial.storage.experiment_fs_path) or {}
            ).get(trial.storage.trial_dir_name)
            if persisted is not None and checkpoint_index(persisted.checkpoint) >= checkpoint_index(folder):
                self.persisting = None
                _reached("persisted", str(trial), n, last)

        def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
            _reached("complete", str(trial), 1, True)

    return Keeper()


def trial(settings: dict[str, Any]) -> None:
    """One Tune trial: a run of ``settings["group"]`` with ``settings["seed"]``, by the
    group's trainer, reporting every checkpoint; resumes from Tune's checkpoint if any."""
    import ray
    from ray import tune

    settings = _unwrap(settings)
    group = Group(**settings["group"])
    cfg = train_config(HERE / "configs" / group.config, group.overrides)
    if settings.get("timesteps"):
        cfg["total_timesteps"] = settings["timesteps"]
    run = Path(tempfile.mkdtemp(prefix="flapmav-trial-"))
    start = tune.get_checkpoint()
    if start is not None:
        start.to_directory(str(run))
    node = ray.get_runtime_context().get_node_id()
    name, reports = tune.get_context().get_trial_name(), itertools.count(1)
    _reached("started", name)

    def report(steps: int, rows: list[dict[str, str]], final: dict[str, Any] | None = None) -> None:
        from train_ppo import write_progress

        n = next(reports)
        stage = Path(tempfile.mkdtemp(prefix="flapmav-ckpt-"))
        write_progress(stage / "progress.csv", rows)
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
        metrics = {
            "timesteps": steps,
            "ep_rew_mean": float(last.get("rollout/ep_rew_mean") or "nan"),
            "node_id": node,
            "done": final is not None,
        }
        if final is not None and "env_runner_nodes" in final:
            metrics["env_runner_nodes"] = final["env_runner_nodes"]
        _reached("staged", name, n, final is not None)
        tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(str(stage)))
        _reached("reported", name, n, final is not None)
        shutil.rmtree(stage, ignore_errors=True)

    if group.trainer == "sb3":
        import train_ppo

        meta = train_ppo.train(cfg, settings["seed"], run, start is not None, progress=False, on_checkpoint=report)
    else:
        import train_rllib

        meta = train_rllib.train(
            cfg, settings["seed"], run, start is not None, group.env_runners, progress=False, on_checkpoint=report
        )
    from train_ppo import progress_rows

    report(meta["timesteps"], progress_rows(run / "progress.csv", None), final=meta)
    shutil.rmtree(run, ignore_errors=True)


def trainable() -> Any:
    """The Tune trainable: :func:`trial`, with its resources from its group."""
    from ray import tune

    def resources(settings: dict[str, Any]) -> Any:  # the trial, then one CPU per env runner
        return tune.PlacementGroupFactory([{"CPU": 1}] * (1 + _unwrap(settings)["group"]["env_runners"]))

    return tune.with_resources(trial, resources)


def run_sweep(
    sweep: Sweep,
    out: Path,
    storage: Path | str,
    name: str,
    resume: bool,
    timesteps: int | None = None,
    max_concurrent: int = 0,
) -> list[Any]:
    """Runs (or resumes) the sweep's Tune experiment and copies each finished run's policy
    into ``out``; returns Tune's results (one per trial). Ray must be initialised.

    Tune deletes no checkpoint (``num_to_keep=None``): :func:`keeper` deletes those the
    state on storage no longer names, and so does this, before resuming (with a killed
    run's newer ones) and at the end (each trial then keeps its last). Storage is written
    file by file whole (:func:`storage_filesystem`)."""
    from ray import tune

    os.environ.setdefault("TUNE_GLOBAL_CHECKPOINT_S", f"{STATE_PERIOD_S:g}")  # read by Tune's driver loop
    path = f"{storage}/{name}"
    fs, root = storage_filesystem(str(storage))
    experiment = f"{root}/{name}"
    if resume:
        if not tune.Tuner.can_restore(experiment, storage_filesystem=fs):
            raise ValueError(f"--resume: no Tune experiment to restore at {path}")
        prune_checkpoints(fs, experiment, persisted_trials(fs, experiment), orphans=True)
        tuner = tune.Tuner.restore(experiment, trainable(), resume_errored=True, storage_filesystem=fs)
    else:
        if tune.Tuner.can_restore(experiment, storage_filesystem=fs):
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
                max_concurrent_trials=max_concurrent or None,
                trial_name_creator=_trial_name,
                trial_dirname_creator=_trial_name,
            ),
            run_config=tune.RunConfig(
                name=name,
                storage_path=root,
                storage_filesystem=fs,
                checkpoint_config=tune.CheckpointConfig(num_to_keep=None),
                callbacks=[keeper()],
                verbose=1,
            ),
        )
    grid = tuner.fit()
    # fit() ends by saving the state and waiting for its upload: it names every trial's last checkpoint.
    prune_checkpoints(fs, experiment, persisted_trials(fs, experiment))
    results = [grid[i] for i in range(len(grid))]
    for r in results:
        if r.error is None and r.checkpoint is not None and (r.metrics or {}).get("done"):
            settings = _unwrap(r.config or {})
            _publish(r.checkpoint, out / settings["group"]["name"] / f"seed{settings['seed']}")
    return results


def _publish(checkpoint: Any, dest: Path) -> None:
    """Copies a finished run's checkpoint to ``dest`` whole: into a hidden sibling first,
    then renamed into place, so a kill mid-copy leaves the old policy or none, never a part
    of one (``flapmav evaluate`` reads only ``seed<S>/``)."""
    part, old = dest.with_name(f".{dest.name}.partial"), dest.with_name(f".{dest.name}.old")
    for d in (part, old):
        shutil.rmtree(d, ignore_errors=True)
    checkpoint.to_directory(str(part))
    if dest.exists():
        os.replace(dest, old)
    os.replace(part, dest)
    shutil.rmtree(old, ignore_errors=True)


def _write_atomic(path: Path, text: str) -> None:
    """Writes ``path`` under another name, then renames it into place."""
    part = path.with_name(f".{path.name}.partial")
    part.write_text(text)
    os.replace(part, path)


def _unwrap(settings: dict[str, Any]) -> dict[str, Any]:
    return settings["run"] if "run" in settings else settings


def _trial_name(t: Any) -> str:
    run = _unwrap(t.config)
    return f"{run['group']['name']}_seed{run['seed']}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path, help="a sweep file (training/sweeps/*.toml)")
    parser.add_argument("--out", type=Path, required=True, help="where the finished policies go")
    parser.add_argument(
        "--storage", type=Path, default=HERE / "runs" / "tune", help="Tune's experiment storage (shared by every node)"
    )
    parser.add_argument("--name", help="the Tune experiment's name (default: the sweep file's)")
    parser.add_argument(
        "--resume", action="store_true", help="restore the interrupted experiment; finished trials are kept"
    )
    parser.add_argument(
        "--address", help="a running Ray cluster to join (auto, or host:port); default: start a local one"
    )
    parser.add_argument("--timesteps", type=int, help="override every run's total_timesteps (for a quick look)")
    parser.add_argument("--groups", nargs="+", metavar="NAME", help="train only these groups of the sweep")
    parser.add_argument(
        "--max-concurrent", type=int, default=0, help="trials at a time (default: as many as the CPUs allow)"
    )
    parser.add_argument("--results", type=Path, help="the evaluation's tables (default: <out>/evaluation)")
    parser.add_argument("--no-evaluate", action="store_true", help="train only")
    parser.add_argument("--tasks", nargs="+", help="evaluate on these maneuvers only (default: all)")
    parser.add_argument(
        "--eval-seeds",
        type=int,
        nargs="+",
        help="the evaluation's episode seeds (default: flapmav_env.study.evaluation.EVAL_SEEDS)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep)
    except ValueError as e:
        parser.error(str(e))
    names = [g.name for g in sweep.groups]
    unknown_groups = sorted(set(args.groups or ()) - set(names))
    if unknown_groups:
        parser.error(f"--groups {' '.join(unknown_groups)}: not groups of {args.sweep} ({', '.join(names)})")
    trained = Sweep(sweep.seeds, tuple(g for g in sweep.groups if g.name in args.groups)) if args.groups else sweep
    if args.max_concurrent < 0:
        parser.error(f"--max-concurrent = {args.max_concurrent} must be >= 0 (0: as the CPUs allow)")
    if args.timesteps is not None and args.timesteps < 1:
        parser.error(f"--timesteps = {args.timesteps} must be at least 1")
    from flapmav_env.study.evaluation import MANEUVER_TASKS

    unknown = sorted(set(args.tasks or ()) - set(MANEUVER_TASKS))
    if unknown:
        parser.error(f"--tasks {' '.join(unknown)}: not maneuvers ({', '.join(MANEUVER_TASKS)})")
    try:
        seam = kill_point()
    except ValueError as e:
        parser.error(str(e))
    if seam is not None and (args.address or os.getsid(0) != os.getpid()):
        parser.error(
            f"{KILL_AT} kills the sweep's process group: only for a local sweep (no --address) that leads its own session (setsid)"
        )
    import ray

    # The trials import the trainers, training/'s scripts, on every node (and see the seam).
    path = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p)
    env = {"PYTHONPATH": path} | ({KILL_AT: str(seam)} if seam is not None else {})
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": env})
    t0 = time.time()
    try:
        results = run_sweep(
            trained,
            args.out,
            args.storage.resolve(),
            args.name or args.sweep.stem,
            args.resume,
            args.timesteps,
            args.max_concurrent,
        )
    except ValueError as e:
        raise SystemExit(str(e)) from None
    finally:
        ray.shutdown()
    wall = time.time() - t0
    failed = [_unwrap(r.config) for r in results if r.error is not None]
    record = args.out / "study.json"
    kept = record.exists() and (args.resume or args.groups)
    before = json.loads(record.read_text()) if kept else {"wall_time_s": 0.0}
    study = {
        "groups": {
            g.name: {"config": g.config, "overrides": list(g.overrides), "trainer": g.trainer} for g in sweep.groups
        },
        "seeds": list(sweep.seeds),
        "sweep": args.sweep.name,
        "wall_time_s": before["wall_time_s"] + wall,
        # --resume's results hold the runs restored as finished; --groups adds to the others'.
        "runs_trained": len(results)
        - len(failed)
        + (before.get("runs_trained", 0) if args.groups and not args.resume else 0),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    _write_atomic(record, json.dumps(study, indent=2) + "\n")
    print(f"{len(results) - len(failed)} of {len(results)} runs done in {wall / 60:.1f} min; policies in {args.out}")
    for f in failed:
        print(f"FAILED: {f['group']['name']} seed {f['seed']} (see Tune's log in {args.storage})")
    if failed:
        return 1
    if not args.no_evaluate:
        from flapmav_env.study.evaluation import EVAL_SEEDS, MANEUVER_TASKS, evaluate

        results_dir = args.results or args.out / "evaluation"
        tasks = tuple(args.tasks or MANEUVER_TASKS)
        evaluate(
            [args.out],
            args.eval_seeds or EVAL_SEEDS,
            out=results_dir,
            tasks=tasks,
            progress=not args.quiet,
            side_by_side=tasks[0],
        )
        print(f"wrote the combined table {results_dir / 'evaluation.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
