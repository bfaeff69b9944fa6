"""The soak (``flapmav soak``, ``make soak``): many vehicles stepped for minutes with random
actions and random resets, through every way flapmav is driven, watching for what short
tests miss: memory that grows, throughput that sags, a value that stops being finite, a
run that no longer replays from its seed.

The time budget is split into phases, one after another, each with ``vehicles`` vehicles
of ``task`` (default Hover):

- **vector** (half the budget, a third per autoreset mode): a
  :class:`flapmav_env.envs.FlapMavVectorEnv` in NEXT_STEP, SAME_STEP and DISABLED autoreset
  (in DISABLED, the vehicles that ended are reset through ``reset_mask``, with a random few
  more);
- **sb3** (15 %): the SB3 adapter, :class:`flapmav_env.envs.sb3.FlapMavVecEnv` (needs the
  ``train`` extra);
- **server** (35 %): a ``flapmav serve`` subprocess on the loopback and
  :data:`SERVER_CLIENTS` client threads holding ``vehicles / SERVER_CLIENTS`` vehicles each,
  which keep connecting, stepping a random number of steps and leaving (needs the
  ``server`` extra).

Actions are uniform in [-1, 1] from a generator seeded by ``seed``; every
:data:`RESET_EVERY` steps on average the whole batch is reset with a fresh seed.

What is measured (``soak.csv``, one row per phase; ``soak_timeline.csv`` every
``interval_s``):

- resident memory (this process's, and the server's in the server phase) at the start
  (after a warm-up of a tenth of the phase, so that one-time allocations are not counted
  as growth) and at the end, and its growth;
- steps per second over time, and the vehicle-steps and hours of simulated flight
  (``env_steps`` counts step calls: in the server phase, every client's, each over its
  own world of ``vehicles / SERVER_CLIENTS``);
- non-finite values in any observation or reward (there must be none);
- a replay: one vehicle of each phase, chosen at random, has every seed, reset and action
  it received recorded since its last seeded reset, and a digest of everything it
  returned. At the end of the phase a fresh one-vehicle environment is driven through
  the same events; the replay is identical when the digests are (for the server phase
  the replay runs in process: a client's world must equal the local one).
"""

from __future__ import annotations

import hashlib
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from gymnasium.vector import AutoresetMode

from ..envs import FlapMavVectorEnv, autoreset_name, env_id_of
from .throughput import cpu_name

#: The phases, in order.
PHASES = ("vector", "sb3", "server")
#: Each phase's share of the time budget.
SHARES = {"vector": 0.5, "sb3": 0.15, "server": 0.35}
#: Client threads of the server phase.
SERVER_CLIENTS = 4
#: Mean env steps between two seeded resets of the whole batch.
RESET_EVERY = 2000
#: The columns of soak.csv.
COLUMNS = (
    "phase", "autoreset", "seconds", "vehicles", "env_steps", "vehicle_steps", "sim_hours", "episodes", "seeded_resets",
    "connections", "rss_start_mb", "rss_end_mb", "rss_growth_pct", "server_rss_start_mb", "server_rss_end_mb",
    "server_rss_growth_pct", "nonfinite", "replay_steps", "replay_identical",
)  # fmt: skip
#: The columns of soak_timeline.csv.
TIMELINE_COLUMNS = ("t_s", "phase", "autoreset", "vehicle_steps", "vehicle_steps_per_s", "rss_mb", "server_rss_mb")


def rss_mb(pid: int | str = "self") -> float:
    """Resident memory of a process (this one by default), MB, from /proc."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS in /proc/{pid}/status")


class Tracked:
    """One vehicle's events since its last seeded reset, and the digest of what it returned."""

    def __init__(self, index: int):
        self.index = index
        self.events: list[tuple[str, Any]] = []
        self.digest = hashlib.blake2b()

    def seeded(self, seed: int, obs: np.ndarray) -> None:
        """The batch was reset with ``seed`` (vehicle i gets seed + i)."""
        self.events, self.digest = [("seed", seed + self.index)], hashlib.blake2b()
        self.digest.update(np.ascontiguousarray(obs[self.index]).tobytes())

    def masked(self, mask: np.ndarray, obs: np.ndarray) -> None:
        if self.events and mask[self.index]:
            self.events.append(("mask", None))
            self.digest.update(np.ascontiguousarray(obs[self.index]).tobytes())

    def stepped(self, actions: np.ndarray, *returned: np.ndarray) -> None:
        if self.events:
            self.events.append(("step", np.array(actions[self.index], copy=True)))
            for r in returned:
                self.digest.update(np.ascontiguousarray(r[self.index]).tobytes())

    @property
    def steps(self) -> int:
        return sum(1 for kind, _ in self.events if kind == "step")


def replay_vector(task: str, mode: AutoresetMode, tracked: Tracked, env_kwargs: dict[str, Any]) -> bool:
    """Drives a fresh one-vehicle :class:`FlapMavVectorEnv` through ``tracked``'s events;
    whether it returns the same (digest)."""
    env = FlapMavVectorEnv(task, 1, autoreset_mode=mode, **env_kwargs)
    digest = hashlib.blake2b()
    try:
        for kind, value in tracked.events:
            if kind == "seed":
                obs, _ = env.reset(seed=[value])
                digest.update(obs[0].tobytes())
            elif kind == "mask":
                obs, _ = env.reset(options={"reset_mask": np.array([True])})
                digest.update(obs[0].tobytes())
            else:
                obs, rew, term, trunc, _ = env.step(value[None])
                for r in (obs, rew, term, trunc):
                    digest.update(np.ascontiguousarray(r[0]).tobytes())
    finally:
        env.close()
    return digest.digest() == tracked.digest.digest()


@dataclass
class PhaseResult:
    """One phase's row of soak.csv (see the module docs)."""

    phase: str
    autoreset: str
    seconds: float = 0.0
    vehicles: int = 0
    env_steps: int = 0
    vehicle_steps: int = 0
    sim_hours: float = 0.0
    episodes: int = 0
    seeded_resets: int = 0
    connections: int = 0
    rss_start_mb: float = 0.0
    rss_end_mb: float = 0.0
    rss_growth_pct: float = 0.0
    server_rss_start_mb: float | None = None
    server_rss_end_mb: float | None = None
    server_rss_growth_pct: float | None = None
    nonfinite: int = 0
    replay_steps: int = 0
    replay_identical: bool = False
    timeline: list[dict[str, Any]] = field(default_factory=list, repr=False)


class _Meter:
    """The phase's clock, memory and timeline, shared by its stepping threads."""

    def __init__(
        self, result: PhaseResult, seconds: float, interval_s: float, t0: float, server_pid: int | None = None
    ):
        self.result, self.seconds, self.interval_s, self.t0 = result, seconds, interval_s, t0
        self.server_pid = server_pid
        self.start = time.perf_counter()
        self.lock = threading.Lock()
        self.warm = False
        self.last_t, self.last_steps = self.start, 0

    def done(self) -> bool:
        return time.perf_counter() - self.start >= self.seconds

    def add(self, env_steps: int, vehicles: int, episodes: int, nonfinite: int) -> None:
        with self.lock:
            r = self.result
            r.env_steps += env_steps
            r.vehicle_steps += env_steps * vehicles
            r.episodes += episodes
            r.nonfinite += nonfinite
            now = time.perf_counter()
            if not self.warm and now - self.start >= 0.1 * self.seconds:
                self.warm = True
                r.rss_start_mb = rss_mb()
                if self.server_pid is not None:
                    r.server_rss_start_mb = rss_mb(self.server_pid)
            if now - self.last_t >= self.interval_s:
                r.timeline.append(
                    {
                        "t_s": round(now - self.t0, 3),
                        "phase": r.phase,
                        "autoreset": r.autoreset,
                        "vehicle_steps": r.vehicle_steps,
                        "vehicle_steps_per_s": (r.vehicle_steps - self.last_steps) / (now - self.last_t),
                        "rss_mb": rss_mb(),
                        "server_rss_mb": rss_mb(self.server_pid) if self.server_pid is not None else None,
                    }
                )
                self.last_t, self.last_steps = now, r.vehicle_steps

    def finish(self, step_s: float) -> None:
        r = self.result
        r.seconds = time.perf_counter() - self.start
        r.rss_end_mb = rss_mb()
        if not self.warm:  # a phase shorter than its warm-up: growth over the whole phase
            r.rss_start_mb = r.rss_start_mb or r.rss_end_mb
        r.rss_growth_pct = 100 * (r.rss_end_mb / r.rss_start_mb - 1)
        if self.server_pid is not None:
            r.server_rss_end_mb = rss_mb(self.server_pid)
            r.server_rss_start_mb = r.server_rss_start_mb or r.server_rss_end_mb
            r.server_rss_growth_pct = 100 * (r.server_rss_end_mb / r.server_rss_start_mb - 1)
        r.sim_hours = r.vehicle_steps * step_s / 3600


def _nonfinite(*arrays: np.ndarray) -> int:
    return sum(int(a.size - np.count_nonzero(np.isfinite(a))) for a in arrays)


def _shape(space: Any) -> tuple[int, ...]:
    """A Box space's shape."""
    return cast(tuple[int, ...], space.shape)


def _step_s(env: Any) -> float:
    """The simulated time of one env step (s): its frame period, as the env renders it."""
    return 1 / float(env.metadata["render_fps"])


def soak_vector(
    task: str,
    mode: AutoresetMode,
    vehicles: int,
    seconds: float,
    rng: np.random.Generator,
    interval_s: float,
    t0: float,
) -> PhaseResult:
    """The vector phase in one autoreset mode."""
    r = PhaseResult("vector", autoreset_name(mode), vehicles=vehicles)
    env = FlapMavVectorEnv(task, vehicles, autoreset_mode=mode)
    meter = _Meter(r, seconds, interval_s, t0)
    tracked = Tracked(int(rng.integers(vehicles)))
    shape = (vehicles, *_shape(env.single_action_space))
    try:
        seed = int(rng.integers(2**31))
        obs, _ = env.reset(seed=seed)
        tracked.seeded(seed, obs)
        r.seeded_resets += 1
        while not meter.done():
            if rng.random() < 1 / RESET_EVERY:
                seed = int(rng.integers(2**31))
                obs, _ = env.reset(seed=seed)
                tracked.seeded(seed, obs)
                r.seeded_resets += 1
            actions = rng.uniform(-1, 1, shape).astype(np.float32)
            obs, rew, term, trunc, _ = env.step(actions)
            tracked.stepped(actions, obs, rew, term, trunc)
            ended = term | trunc
            bad = _nonfinite(obs, rew)
            if mode == AutoresetMode.DISABLED:
                mask = ended | (rng.random(vehicles) < 1 / RESET_EVERY)
                if mask.any():
                    obs, _ = env.reset(options={"reset_mask": mask})
                    tracked.masked(mask, obs)
                    bad += _nonfinite(obs[mask])
            meter.add(1, vehicles, int(ended.sum()), bad)
        meter.finish(_step_s(env))
    finally:
        env.close()
    r.replay_steps = tracked.steps
    r.replay_identical = replay_vector(task, mode, tracked, {})
    return r


def soak_sb3(
    task: str, vehicles: int, seconds: float, rng: np.random.Generator, interval_s: float, t0: float
) -> PhaseResult:
    """The SB3 adapter's phase (SB3's same-step autoreset)."""
    from ..envs.sb3 import FlapMavVecEnv

    env_id = env_id_of(task)
    r = PhaseResult("sb3", autoreset_name(AutoresetMode.SAME_STEP), vehicles=vehicles)
    env = FlapMavVecEnv(env_id, vehicles)
    meter = _Meter(r, seconds, interval_s, t0)
    tracked = Tracked(int(rng.integers(vehicles)))
    shape = (vehicles, *_shape(env.action_space))

    def seeded_reset() -> None:
        seed = int(rng.integers(2**31))
        env.seed(seed)
        tracked.seeded(seed, cast(np.ndarray, env.reset()))
        r.seeded_resets += 1

    try:
        seeded_reset()
        while not meter.done():
            if rng.random() < 1 / RESET_EVERY:
                seeded_reset()
            actions = rng.uniform(-1, 1, shape).astype(np.float32)
            obs, rew, done, _ = env.step(actions)
            obs = cast(np.ndarray, obs)
            tracked.stepped(actions, obs, rew, done)
            meter.add(1, vehicles, int(done.sum()), _nonfinite(obs, rew))
        meter.finish(_step_s(env.venv))
    finally:
        env.close()
    # The replay: a one-vehicle adapter through the same events.
    one = FlapMavVecEnv(env_id, 1)
    digest = hashlib.blake2b()
    try:
        for kind, value in tracked.events:
            if kind == "seed":
                one.seed(value)
                digest.update(cast(np.ndarray, one.reset())[0].tobytes())
            else:
                obs, rew, done, _ = one.step(value[None])
                obs = cast(np.ndarray, obs)
                for a in (obs, rew, done):
                    digest.update(np.ascontiguousarray(a[0]).tobytes())
    finally:
        one.close()
    r.replay_steps, r.replay_identical = tracked.steps, digest.digest() == tracked.digest.digest()
    return r


def soak_server(
    task: str, vehicles: int, seconds: float, rng: np.random.Generator, interval_s: float, t0: float
) -> PhaseResult:
    """The server phase: clients that connect, step and leave, against one server."""
    from ..serving.remote import RemoteVectorEnv
    from ..serving.server import ServerProcess

    per_client = max(1, vehicles // SERVER_CLIENTS)
    r = PhaseResult("server", autoreset_name(AutoresetMode.NEXT_STEP), vehicles=per_client * SERVER_CLIENTS)
    mode = AutoresetMode.NEXT_STEP
    seeds = rng.integers(2**31, size=SERVER_CLIENTS)
    replays: list[Tracked] = []
    errors: list[BaseException] = []
    with ServerProcess() as server:
        meter = _Meter(r, seconds, interval_s, t0, server_pid=server.process.pid)

        def client(k: int) -> None:
            crng = np.random.default_rng(int(seeds[k]))
            try:
                while not meter.done():
                    env = RemoteVectorEnv(
                        address=server.address, task=env_id_of(task), num_envs=per_client, autoreset_mode=mode
                    )
                    with meter.lock:
                        r.connections += 1
                    tracked = Tracked(int(crng.integers(per_client)))
                    try:
                        seed = int(crng.integers(2**31))
                        tracked.seeded(seed, env.reset(seed=seed)[0])
                        shape = (per_client, *_shape(env.single_action_space))
                        for _ in range(int(crng.integers(50, 400))):
                            if meter.done():
                                break
                            actions = crng.uniform(-1, 1, shape).astype(np.float32)
                            obs, rew, term, trunc, _ = env.step(actions)
                            tracked.stepped(actions, obs, rew, term, trunc)
                            meter.add(1, per_client, int((term | trunc).sum()), _nonfinite(obs, rew))
                    finally:
                        env.close()
                    if k == 0 and (not replays or tracked.steps > replays[0].steps):
                        replays[:] = [tracked]
            except BaseException as e:  # reported after the phase, with the others stopped
                errors.append(e)

        threads = [threading.Thread(target=client, args=(k,), daemon=True) for k in range(SERVER_CLIENTS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        local = FlapMavVectorEnv(task, 1)
        meter.finish(_step_s(local))
        local.close()
    if errors:
        raise RuntimeError(f"a soak client failed: {errors[0]!r}") from errors[0]
    if replays:
        r.replay_steps = replays[0].steps
        r.replay_identical = replay_vector(task, mode, replays[0], {})
    return r


def available(phase: str) -> str | None:
    """Why ``phase`` cannot run here (a missing extra), or None."""
    try:
        if phase == "sb3":
            import stable_baselines3  # noqa: F401
        elif phase == "server":
            import dm_env_rpc  # noqa: F401
    except ImportError:
        return f"the {'train' if phase == 'sb3' else 'server'} extra is not installed"
    return None


def run_soak(
    seconds: float,
    vehicles: int = 1024,
    task: str = "Hover",
    seed: int = 0,
    phases: tuple[str, ...] = PHASES,
    interval_s: float = 5.0,
    progress: Callable[[str], None] | None = print,
) -> list[PhaseResult]:
    """Runs the soak's ``phases`` within ``seconds`` in all (see the module docs)."""
    if not (seconds > 0 and np.isfinite(seconds)):
        raise ValueError(f"seconds = {seconds!r} must be a positive number")
    if not (isinstance(vehicles, int) and 1 <= vehicles <= 65536):
        raise ValueError(f"vehicles = {vehicles!r} is outside the allowed range [1, 65536]")
    if not (interval_s > 0 and np.isfinite(interval_s)):
        raise ValueError(f"interval_s = {interval_s!r} must be a positive number")
    unknown = [p for p in phases if p not in PHASES]
    if unknown or not phases:
        raise ValueError(f"phases = {list(phases)!r}: each must be one of {', '.join(PHASES)}")
    rng = np.random.default_rng(seed)
    share = sum(SHARES[p] for p in phases)
    t0 = time.perf_counter()
    results: list[PhaseResult] = []
    for phase in phases:
        budget = seconds * SHARES[phase] / share
        if phase == "vector":
            for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED):
                results.append(soak_vector(task, mode, vehicles, budget / 3, rng, interval_s, t0))
                _say(progress, results[-1])
        elif phase == "sb3":
            results.append(soak_sb3(task, vehicles, budget, rng, interval_s, t0))
            _say(progress, results[-1])
        else:
            results.append(soak_server(task, vehicles, budget, rng, interval_s, t0))
            _say(progress, results[-1])
    return results


def _say(progress: Callable[[str], None] | None, r: PhaseResult) -> None:
    if progress is not None:
        progress(
            f"{r.phase:>6} {r.autoreset:<9} {r.vehicle_steps / r.seconds:>9.0f} vehicle-steps/s, RSS {r.rss_start_mb:.0f} -> "
            f"{r.rss_end_mb:.0f} MB, {r.nonfinite} non-finite, replay of {r.replay_steps} steps "
            f"{'identical' if r.replay_identical else 'DIFFERS'}"
        )


def rows(results: list[PhaseResult]) -> list[dict[str, Any]]:
    """The rows of soak.csv."""
    return [{k: v for k, v in asdict(r).items() if k != "timeline"} for r in results]


def timeline(results: list[PhaseResult]) -> list[dict[str, Any]]:
    """The rows of soak_timeline.csv."""
    return [row for r in results for row in r.timeline]


def markdown(results: list[PhaseResult], seconds: float) -> str:
    """The soak's table, as on the reliability page (docs/results/reliability.md)."""
    lines = [
        "| phase | autoreset | vehicles | vehicle-steps | simulated flight (h) | vehicle-steps/s | RSS start → end (MB) | RSS growth | non-finite | replay |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in results:
        server = (
            ""
            if r.server_rss_growth_pct is None
            else f"; server {r.server_rss_start_mb:.0f} → {r.server_rss_end_mb:.0f} ({r.server_rss_growth_pct:+.2f} %)"
        )
        lines.append(
            f"| {r.phase} | {r.autoreset} | {r.vehicles} | {r.vehicle_steps:,} | {r.sim_hours:.1f} | {r.vehicle_steps / r.seconds:,.0f} | "
            f"{r.rss_start_mb:.0f} → {r.rss_end_mb:.0f}{server} | {r.rss_growth_pct:+.2f} % | {r.nonfinite} | "
            f"{'identical' if r.replay_identical else 'DIFFERS'} ({r.replay_steps} steps) |"
        )
    total = sum(r.vehicle_steps for r in results)
    hours = sum(r.sim_hours for r in results)
    lines += [
        "",
        f"{total:,} vehicle-steps ({hours:.0f} hours of simulated flight) in {seconds:.0f} s on {cpu_name()}. "
        "RSS growth is from the end of each phase's warm-up (its first tenth) to its end; the server phase's clients "
        f"connected {sum(r.connections for r in results)} times in all.",
    ]
    return "\n".join(lines) + "\n"
