"""The checks every environment shares (flapmav_env.envs.checks): each names the argument,
its value and the allowed range, and none clips or reinterprets what it was given."""

import threading

import numpy as np
import pytest

from flapmav_env.envs import checks


@pytest.mark.parametrize(
    ("call", "error", "needle"),
    [
        (lambda: checks.actions([[0.0] * 5], (2, 5)), ValueError, "actions have shape (1, 5), expected (2, 5)"),
        (lambda: checks.actions(np.array([1j] * 5), (5,)), TypeError, "dtype complex128"),
        (lambda: checks.actions([[0.0], [0.0, 1.0]], (2, 1)), ValueError, "is not an array of numbers of shape (2, 1)"),
        (lambda: checks.seed(-1), ValueError, "seed = -1 is outside the allowed range [0, 2**64 - 1]"),
        (lambda: checks.seed(True), TypeError, "seed = True must be an int"),
        (lambda: checks.vector_seeds(2**64 - 2, 3), ValueError, "[0, 18446744073709551613] for num_envs = 3"),
        (lambda: checks.vector_seeds([1, 2], 3), ValueError, "a list of 2"),
        (lambda: checks.num_envs(0), ValueError, "num_envs = 0 is outside the allowed range [1, 1048576]"),
        (lambda: checks.threads(70000), ValueError, "threads = 70000 is outside the allowed range [0, 65535]"),
        (
            lambda: checks.reset_mask({"reset_mask": [1, 0]}, 2),
            ValueError,
            "reset_mask must be a bool array of shape (num_envs,) = (2,)",
        ),
        (lambda: checks.observations(np.full(3, np.nan), 3, single=True), ValueError, "non-finite value (at (0, 0))"),
        (
            lambda: checks.autoreset_name("sometimes"),
            ValueError,
            "autoreset_mode = 'sometimes' is not one of AutoresetMode.NEXT_STEP",
        ),
    ],
)
def test_each_check_names_the_argument_its_value_and_the_range(call, error, needle):
    with pytest.raises(error) as raised:
        call()
    assert needle in str(raised.value)


def test_values_pass_unchanged():
    a = np.array([[0.5, -1.0]], dtype=np.float32)
    assert checks.actions(a, (1, 2)) is a  # already right: no copy
    assert checks.actions([[2.0, 3.0]], (1, 2)).tolist() == [
        [2.0, 3.0]
    ]  # out of [-1, 1]: the core refuses it, unclipped
    assert checks.vector_seeds(7, 3) == [7, 8, 9] and checks.vector_seeds(None, 2) == [None, None]
    assert checks.short("x" * 100).endswith("...") and len(checks.short("x" * 100)) == 60


def test_one_thread_at_a_time_and_the_same_thread_may_enter_again():
    guard = checks.OneThread(object())
    inside, release, errors = threading.Event(), threading.Event(), []

    def hold():
        with guard("step"):
            with guard("step_arrays"):  # reentrant in its own thread
                inside.set()
                release.wait(10)

    worker = threading.Thread(target=hold)
    worker.start()
    inside.wait(10)
    try:
        with guard("reset"):
            pass
    except RuntimeError as e:
        errors.append(str(e))
    release.set()
    worker.join(10)
    assert errors == [
        "object is in use by another thread: reset() was called while another thread is resetting or stepping it; use one environment per thread"
    ]
    with guard("reset"):  # free again
        pass
