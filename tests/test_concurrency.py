"""Environments and threads (issue 16): one environment stepped (or reset) from two threads
at once refuses the second call with a clean RuntimeError and keeps the state of a
single-threaded run; separate environments in separate threads step in parallel, with the
GIL released inside the core, and give the bits of serial stepping."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from flapmav_env.envs import FlapMavEnv, FlapMavVectorEnv


class _HeldBatch:
    """The core batch of an env, whose ``step`` (or ``reset``) waits inside, until released,
    once ``hold`` is set: a thread stays in the middle of a step for as long as the test
    needs, as it does while the core runs with the GIL released."""

    def __init__(self, batch):
        self._batch = batch
        self.hold = False
        self.inside = threading.Event()
        self.release = threading.Event()

    def __getattr__(self, name):
        return getattr(self._batch, name)

    def _wait(self):
        if self.hold:
            self.inside.set()
            assert self.release.wait(30), "the test never released the step"

    def step(self, *args):
        self._wait()
        return self._batch.step(*args)

    def reset(self, *args):
        self._wait()
        return self._batch.reset(*args)


def _states(env):
    batch = env._batch
    return [batch.state_json(i) for i in range(batch.num_envs)]


def _make(kind):
    return FlapMavEnv("Circle") if kind == "single" else FlapMavVectorEnv("Circle", num_envs=3)


def _steady(kind):
    """A hover that 40 steps of zero action never end (open loop, it is lost after 63)."""
    return (
        FlapMavEnv("Hover", duration_s=60.0)
        if kind == "single"
        else FlapMavVectorEnv("Hover", num_envs=3, duration_s=60.0)
    )


def _action(env, kind, k):
    shape = (3, 5) if kind == "vector" else (5,)
    return np.full(shape, 0.1 * ((k % 5) - 2), dtype=np.float32)


@pytest.mark.parametrize("kind", ["single", "vector"])
@pytest.mark.parametrize("first, second", [("step", "step"), ("step", "reset"), ("reset", "step"), ("reset", "reset")])
def test_a_second_thread_is_refused_while_one_steps(kind, first, second):
    env = _make(kind)
    env.reset(seed=7)
    env.step(_action(env, kind, 0))
    held = _HeldBatch(env._batch)
    env._batch = held
    held.hold = True
    calls = {"step": lambda: env.step(_action(env, kind, 1)), "reset": lambda: env.reset(seed=11)}
    errors = []
    worker = threading.Thread(target=lambda: errors.append(None) if calls[first]() is not None else None)
    worker.start()
    assert held.inside.wait(30)
    with pytest.raises(RuntimeError, match="in use by another thread"):
        calls[second]()
    held.hold = False
    held.release.set()
    worker.join(30)
    assert errors == [None], "the first call did not finish"
    # The state is that of the single-threaded run: reset(7), step(0), then the first call.
    reference = _make(kind)
    reference.reset(seed=7)
    reference.step(_action(reference, kind, 0))
    out = calls_ref = {
        "step": lambda: reference.step(_action(reference, kind, 1)),
        "reset": lambda: reference.reset(seed=11),
    }[first]()
    assert _states(env) == _states(reference)
    np.testing.assert_array_equal(env.buffers.obs, reference.buffers.obs)
    # and both go on alike.
    a, b = env.step(_action(env, kind, 2)), reference.step(_action(reference, kind, 2))
    np.testing.assert_array_equal(a[0], b[0])
    del out, calls_ref


def test_the_sb3_path_is_guarded_too():
    env = FlapMavVectorEnv(num_envs=2)
    env.reset(seed=0)
    held = _HeldBatch(env._batch)
    env._batch, held.hold = held, True
    worker = threading.Thread(target=env.step_arrays, args=(np.zeros((2, 5), np.float32),))
    worker.start()
    assert held.inside.wait(30)
    with pytest.raises(RuntimeError, match="in use by another thread"):
        env.step_arrays(np.zeros((2, 5), np.float32))
    held.hold = False
    held.release.set()
    worker.join(30)
    env.step(np.zeros((2, 5), np.float32))  # the lock was released


@pytest.mark.parametrize("kind", ["single", "vector"])
def test_two_threads_hammering_one_env_never_corrupt_it(kind):
    """Real steps, no stand-in: two threads step one env from a barrier, many times. Each
    call either steps or is refused cleanly; the state is that of as many single-threaded
    steps as succeeded."""
    env = _steady(kind)
    env.reset(seed=3)
    done = []
    refused = []
    barrier = threading.Barrier(2)

    def run(thread):
        for _ in range(20):
            barrier.wait(30)
            try:
                env.step(np.zeros_like(_action(env, kind, 0)))
                done.append(thread)
            except RuntimeError as e:
                assert "in use by another thread" in str(e)
                refused.append(thread)

    threads = [threading.Thread(target=run, args=(t,)) for t in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert len(done) + len(refused) == 40
    reference = _steady(kind)
    reference.reset(seed=3)
    for _ in done:
        reference.step(np.zeros_like(_action(reference, kind, 0)))
    assert _states(env) == _states(reference)


# --- separate envs in separate threads ---------------------------------------------------

# A long step: many vehicles, many cycles, one core thread each.
LONG = dict(num_envs=64, cycles_per_step=25, threads=1)


class _Stamped:
    """Records (start, end) of each core step, taken right around the core call."""

    def __init__(self, batch):
        self._batch = batch
        self.spans = []

    def __getattr__(self, name):
        return getattr(self._batch, name)

    def step(self, *args):
        t0 = time.perf_counter()
        self._batch.step(*args)
        self.spans.append((t0, time.perf_counter()))


def test_python_runs_while_the_core_steps():
    env = FlapMavVectorEnv("Hover", **LONG)
    env.reset(seed=0)
    stamped = _Stamped(env._batch)
    env._batch = stamped
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    counter = threading.Thread(target=count)
    counter.start()
    try:
        for _ in range(3):
            env.step(np.zeros((LONG["num_envs"], 5), np.float32))
    finally:
        stop.set()
        counter.join(30)
    ticks_ = np.array(ticks)
    # Python bytecode ran in the middle half of a core step: the core held no GIL then.
    inside = max(
        int(np.count_nonzero((ticks_ > a + (b - a) / 4) & (ticks_ < b - (b - a) / 4))) for a, b in stamped.spans
    )
    assert inside >= 10, (
        f"{inside} ticks of the Python thread in the middle of a core step ({[b - a for a, b in stamped.spans]} s)"
    )


def test_separate_envs_step_in_parallel_threads_as_they_step_serially():
    n, steps = LONG["num_envs"], 3
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-0.3, 0.3, (steps, n, 5)).astype(np.float32) for _ in range(2)]

    def run(env, acts, out):
        for a in acts:
            out.append(env.step(a)[:4])

    serial = []
    for t in range(2):
        env = FlapMavVectorEnv("Square", **LONG)
        env.reset(seed=10 + t)
        out = []
        run(env, actions[t], out)
        serial.append(out)

    for _ in range(5):
        envs = [FlapMavVectorEnv("Square", **LONG) for _ in range(2)]
        for t, env in enumerate(envs):
            env.reset(seed=10 + t)
            env._batch = _Stamped(env._batch)
        outs = [[], []]
        barrier = threading.Barrier(2)
        threads = [
            threading.Thread(
                target=lambda t=t, barrier=barrier, envs=envs, outs=outs: (
                    barrier.wait(30),
                    run(envs[t], actions[t], outs[t]),
                )
            )
            for t in range(2)
        ]
        for th in threads:
            th.start()
        for th in threads:
            th.join(120)
        for t in range(2):  # bit for bit
            for got, want in zip(outs[t], serial[t]):
                for g, w in zip(got, want):
                    np.testing.assert_array_equal(g, w)
        # Did two core steps run at once? (Without the GIL released they cannot overlap.)
        a, b = envs[0]._batch.spans, envs[1]._batch.spans
        overlap = max(min(e1, e2) - max(s1, s2) for s1, e1 in a for s2, e2 in b)
        shortest = min(e - s for s, e in a + b)
        if overlap > 0.5 * shortest:
            return
    pytest.fail(
        f"no two core steps overlapped by half a step in 5 tries (best overlap {overlap:.4f} s, shortest step {shortest:.4f} s)"
    )
