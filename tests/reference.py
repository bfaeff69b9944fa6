"""Reference integration of the single-wing model, for tests only.

A second, independent implementation of MODEL.md §2.1-§2.4 and §4, written plainly in
Python and integrated with scipy's adaptive ``solve_ivp`` (DOP853) at tight tolerances,
each half-stroke separately so that the reversals (where s flips and phi_ddot jumps)
are integration end points. The stroke averages ride along as quadrature states.
Parameters come from ``flapmav_env.Params``: their defaults are the Rust core's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from flapmav_env import Params

RTOL = 1e-11
ATOL = 1e-14


@dataclass
class ReferenceAverages:
    lift_N: float
    thrust_N: float
    lateral_N: float
    stroke_power_W: float
    pitch_min: float
    pitch_max: float


def _kinematics(t: float, back: bool, amplitude: float, omega: float, split: float, bias: float):
    """phi, phi_dot, phi_ddot and s at time t in the cycle (§2.1)."""
    period = 2 * np.pi / omega
    if back:
        w_h = omega / (2 * split)
        theta = w_h * t
        s = -1.0
    else:
        w_h = omega / (2 * (1 - split))
        theta = np.pi + w_h * (t - split * period)
        s = 1.0
    return (
        bias + amplitude * np.cos(theta),
        -amplitude * w_h * np.sin(theta),
        -amplitude * w_h**2 * np.cos(theta),
        s,
    )


def stroke_average(
    krot: float,
    psi0: float = 0.0,
    *,
    bias: float | None = None,
    amplitude: float | None = None,
    omega: float | None = None,
    split: float | None = None,
    params: Params | None = None,
    cycles: int | None = None,
) -> ReferenceAverages:
    """Stroke averages of one wing over the last of ``cycles`` cycles from rest."""
    p = params or Params()
    amplitude = p.stroke_amplitude if amplitude is None else amplitude
    omega = p.stroke_omega if omega is None else omega
    split = p.stroke_split if split is None else split
    bias = p.stroke_bias if bias is None else bias
    cycles = p.warmup_cycles + 1 if cycles is None else cycles
    r4 = p.wing_span**4
    r_cop = p.r_cop_per_span * p.wing_span
    z_cop = p.z_cop_per_span * p.wing_span

    def rhs(t, y, back):
        psi, dpsi = y[0], y[1]
        phi, dphi, ddphi, s = _kinematics(t, back, amplitude, omega, split, bias)
        alpha = np.pi / 2 + s * psi  # §2.2
        c_n = 3.4 * np.sin(alpha)  # §2.3
        c_t = 0.4 * np.cos(2 * alpha) ** 2 if 0.0 <= alpha <= np.pi / 4 else 0.0
        f_n = p.rho * p.s1 * r4 * c_n * dphi**2 + p.c_rot * p.rho * p.s2 * r4 * s * dpsi * abs(dphi)
        f_t = p.rho * p.s1 * r4 * c_t * dphi**2
        lift = f_n * np.cos(alpha) - f_t * np.sin(alpha)
        drag = f_n * np.sin(alpha) + f_t * np.cos(alpha)
        ddpsi = (-p.b_psi * dpsi - krot * (psi - psi0) - s * z_cop * f_n) / p.j_psi  # §2.4
        tau = s * r_cop * drag + p.j_phi * ddphi + p.b_phi * dphi  # §4
        return [dpsi, ddpsi, lift, -s * drag * np.cos(phi), s * drag * np.sin(phi), abs(tau * dphi)]

    period = 2 * np.pi / omega
    y = np.array([psi0, 0.0, 0.0, 0.0, 0.0, 0.0])
    pitch = []
    for _ in range(cycles):
        y[2:] = 0.0
        pitch = []
        for back, (t0, t1) in ((True, (0.0, split * period)), (False, (split * period, period))):
            sol = solve_ivp(rhs, (t0, t1), y, args=(back,), method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
            if not sol.success:
                raise RuntimeError(sol.message)
            pitch.append(sol.sol(np.linspace(t0, t1, 2001))[0])
            y = sol.y[:, -1].copy()
    psi = np.concatenate(pitch)
    return ReferenceAverages(
        lift_N=y[2] / period,
        thrust_N=y[3] / period,
        lateral_N=y[4] / period,
        stroke_power_W=y[5] / period,
        pitch_min=float(psi.min()),
        pitch_max=float(psi.max()),
    )


def wing_cycle_energies(
    krot: float,
    psi0: float,
    start: tuple[float, float, float, float],
    *,
    params: Params | None = None,
    terms: tuple[bool, bool, bool] = (True, True, True),
) -> tuple[float, float]:
    """Stroke energy and impedance energy (J) of one wing over one nominal stroke cycle
    (§2.1, δ = 0.5, no bias) from the joint state ``start`` = (psi, psi_dot, filtered
    log10 k_rot, filtered psi0), the 10 Hz filters moving toward the command (``krot``,
    ``psi0``) (§2.4), with hover airflow. ``terms`` switches the three terms of P_IM (§4)
    on or off, so that a test can show that each one counts."""
    p = params or Params()
    amplitude, omega = p.stroke_amplitude, p.stroke_omega
    r4 = p.wing_span**4
    r_cop = p.r_cop_per_span * p.wing_span
    z_cop = p.z_cop_per_span * p.wing_span
    omega_c = 2 * np.pi * p.impedance_filter_hz
    a2r6 = p.a2r6

    def rhs(t, y, back):
        psi, dpsi, log_k, psi0_f = y[0], y[1], y[2], y[3]
        phi, dphi, ddphi, s = _kinematics(t, back, amplitude, omega, 0.5, 0.0)
        alpha = np.pi / 2 + s * psi  # §2.2
        c_n = 3.4 * np.sin(alpha)  # §2.3
        c_t = 0.4 * np.cos(2 * alpha) ** 2 if 0.0 <= alpha <= np.pi / 4 else 0.0
        f_n = p.rho * p.s1 * r4 * c_n * dphi**2 + p.c_rot * p.rho * p.s2 * r4 * s * dpsi * abs(dphi)
        drag = f_n * np.sin(alpha) + p.rho * p.s1 * r4 * c_t * dphi**2 * np.cos(alpha)
        k = 10.0**log_k
        dlog_k = omega_c * (np.log10(krot) - log_k)  # §2.4: the filter acts on log10 k_rot ...
        dpsi0 = omega_c * (psi0 - psi0_f)  # ... and on psi0
        dk = k * np.log(10.0) * dlog_k
        ddpsi = (-p.b_psi * dpsi - k * (psi - psi0_f) - s * z_cop * f_n) / p.j_psi
        tau = s * r_cop * drag + p.j_phi * ddphi + p.b_phi * dphi  # §4
        p_im = (
            terms[0] * k * k * dk / (8 * a2r6)
            + terms[1] * 0.5 * dk * (psi - psi0_f) ** 2
            - terms[2] * k * (psi - psi0_f) * dpsi0
        )
        return [dpsi, ddpsi, dlog_k, dpsi0, abs(tau * dphi), abs(p_im)]

    period = 2 * np.pi / omega
    y = np.array([*start, 0.0, 0.0])
    for back, (t0, t1) in ((True, (0.0, 0.5 * period)), (False, (0.5 * period, period))):
        sol = solve_ivp(rhs, (t0, t1), y, args=(back,), method="DOP853", rtol=RTOL, atol=ATOL)
        if not sol.success:
            raise RuntimeError(sol.message)
        y = sol.y[:, -1].copy()
    return float(y[4]), float(y[5])
