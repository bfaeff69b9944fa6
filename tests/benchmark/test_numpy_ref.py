"""The NumPy model of the throughput benchmark (flapmav_env.benchmark.numpy_ref) is the Rust model."""

import numpy as np

import flapmav_env as fm
from flapmav_env import _core
from flapmav_env.benchmark.numpy_ref import NumpyVehicles


def test_the_numpy_reference_is_the_rust_model(perturbed_states):
    p = fm.Params()
    k = fm.trim().k_op
    cmd = dict(krot=0.8 * k, psi0=0.1, omega=p.stroke_omega * 1.05, split=0.45, bias=0.05)
    states = perturbed_states(5)
    rust = states.copy()
    _core.time_step_batch(rust, cycles=2, threads=1, params=None, plain=False, **cmd)
    ref = NumpyVehicles(p, states, cmd["krot"], cmd["psi0"], cmd["omega"], cmd["split"], cmd["bias"])
    ref.step_cycle()
    ref.step_cycle()
    np.testing.assert_allclose(ref.y, rust, rtol=1e-9, atol=1e-12)
