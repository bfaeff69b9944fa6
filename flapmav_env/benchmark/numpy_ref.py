"""The full vehicle (MODEL.md §2-§4) in NumPy, vectorised over a batch: the reference a
user would otherwise write, for ``flapmav bench-throughput``.

It implements the same equations with the same integrator as the Rust core
(``rust/flapmav-core/src/vehicle.rs``): hover airflow, both wings, the 10 Hz filters, the
6-DoF body, ETDRK4 for the body's rotational damping, the cycle cut at both reversals. All
vehicles of the batch share one command (they may differ in state). A test holds it to the
Rust core within 1e-9.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _core

# The layout of the state, from the core (``_core.STATE_FIELDS``): position, body velocity,
# quaternion w x y z, body rates, each wing's psi, dpsi, log10 k, psi0, bias, energies.
_START = {f["name"]: f["start"] for f in _core.STATE_FIELDS}
N = sum(f["len"] for f in _core.STATE_FIELDS)
POS, VEL, QUAT, OMEGA = _START["position_m"], _START["velocity_mps"], _START["attitude"], _START["rates"]
WING_R, WING_L, BIAS = _START["wing_r"], _START["wing_l"], _START["bias"]
E_STROKE, E_IMP = _START["energy_stroke_J"], _START["energy_impedance_J"]


def _etd(lam: float, h: float) -> tuple[float, float, float, float, float, float]:
    """ETDRK4 coefficients for decay rate lam (see vehicle.rs, Etd::new)."""
    z = -lam * h
    q = 0.5 * h if z == 0 else h * math.expm1(0.5 * z) / z
    if abs(z) < 1.0:
        c1 = c2 = c3 = 0.0
        zn = 1.0
        f3, f2, f1 = 1 / 6, 0.5, 1.0  # 1/(n+3)!, 1/(n+2)!, 1/(n+1)!
        for n in range(24):
            c1 += zn * (4 * f3 - 3 * f2 + f1)
            c2 += zn * (f2 - 2 * f3)
            c3 += zn * (4 * f3 - f2)
            zn *= z
            m = n + 4
            f3, f2, f1 = f3 / m, f3, f2
        return math.exp(z), math.exp(0.5 * z), q, h * c1, h * c2, h * c3
    ez, z3 = math.exp(z), z**3
    return (
        ez,
        math.exp(0.5 * z),
        q,
        h * (-4 - z + ez * (4 - 3 * z + z * z)) / z3,
        h * (2 + z + ez * (z - 2)) / z3,
        h * (-4 - 3 * z - z * z + ez * (4 - z)) / z3,
    )


def abs_simpson(a: np.ndarray, m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The integral over [0, 1] of |q| for the quadratic q through (0, a), (1/2, m), (1, b),
    elementwise: ``flapmav_core::energy::abs_simpson``, the same arithmetic."""
    c0, c1, c2 = a, 4.0 * m - 3.0 * a - b, 2.0 * (a + b) - 4.0 * m

    def integral(s: np.ndarray | float) -> np.ndarray:
        return s * (c0 + s * (0.5 * c1 + s * (c2 / 3.0)))

    scale = np.maximum(np.maximum(np.abs(a), np.abs(m)), np.abs(b))
    quadratic = np.abs(c2) > 1e-12 * scale
    disc = c1 * c1 - 4.0 * c2 * c0
    with np.errstate(divide="ignore", invalid="ignore"):
        q = -0.5 * (c1 + np.copysign(np.sqrt(np.maximum(disc, 0.0)), c1))
        two = quadratic & (disc > 0.0)
        r1 = np.where(two, q / c2, np.where(~quadratic & (c1 != 0.0), -c0 / c1, 1.0))
        r2 = np.where(two & (q != 0.0), c0 / q, 1.0)
    r1, r2 = np.clip(np.nan_to_num(r1, nan=1.0), 0.0, 1.0), np.clip(np.nan_to_num(r2, nan=1.0), 0.0, 1.0)
    lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
    q_lo, q_hi = integral(lo), integral(hi)
    return np.abs(q_lo) + np.abs(q_hi - q_lo) + np.abs(integral(1.0) - q_hi)


class NumpyVehicles:
    """A batch of vehicles under one fixed command, stepped a stroke cycle at a time."""

    def __init__(
        self,
        params: _core.Params,
        states: np.ndarray,
        krot: float,
        psi0: float,
        omega: float,
        split: float,
        bias: float,
    ):
        self.p = params.to_dict()
        self.y = np.array(states, dtype=np.float64)
        if self.y.ndim != 2 or self.y.shape[1] != N:
            raise ValueError(f"states must be (batch, {N}), got {self.y.shape}")
        self.krot, self.psi0, self.omega, self.split, self.bias = krot, psi0, omega, split, bias

    def _rates(
        self, t: float, y: np.ndarray, back: bool, half_start: float, omega_h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The state's rates (the stroke energy's left at zero) and each wing's signed stroke
        power (batch x 2), whose magnitudes the step integrates (§4)."""
        p = self.p
        r_cop = p["r_cop_per_span"] * p["wing_span"]
        z_cop = p["z_cop_per_span"] * p["wing_span"]
        r4 = p["wing_span"] ** 4
        wc = 2 * math.pi * p["impedance_filter_hz"]
        s = -1.0 if back else 1.0
        theta = omega_h * (t - half_start) + (0.0 if back else math.pi)
        a0 = p["stroke_amplitude"]
        sin_t, cos_t = math.sin(theta), math.cos(theta)
        bias = y[:, BIAS]
        dbias = wc * (self.bias - bias)
        phi = bias + a0 * cos_t
        dphi = dbias - a0 * omega_h * sin_t
        ddphi = -wc * dbias - a0 * omega_h**2 * cos_t
        qw, qx, qy, qz = (y[:, QUAT + i] for i in range(4))
        norm = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        w, x, yy, z = qw / norm, qx / norm, qy / norm, qz / norm
        # Rotation body -> world.
        rot = np.empty((y.shape[0], 3, 3))
        rot[:, 0, 0] = 1 - 2 * (yy * yy + z * z)
        rot[:, 0, 1] = 2 * (x * yy - w * z)
        rot[:, 0, 2] = 2 * (x * z + w * yy)
        rot[:, 1, 0] = 2 * (x * yy + w * z)
        rot[:, 1, 1] = 1 - 2 * (x * x + z * z)
        rot[:, 1, 2] = 2 * (yy * z - w * x)
        rot[:, 2, 0] = 2 * (x * z - w * yy)
        rot[:, 2, 1] = 2 * (yy * z + w * x)
        rot[:, 2, 2] = 1 - 2 * (x * x + yy * yy)
        v = y[:, VEL : VEL + 3]
        om = y[:, OMEGA : OMEGA + 3]
        dy = np.zeros_like(y)
        power = np.zeros((y.shape[0], 2))
        force = np.zeros((y.shape[0], 3))
        torque = np.zeros((y.shape[0], 3))
        sin_phi, cos_phi = np.sin(phi), np.cos(phi)
        for side, (i, mirror) in enumerate(((WING_R, 1.0), (WING_L, -1.0))):
            psi, dpsi, logk, psi0f = (y[:, i + j] for j in range(4))
            sin_psi, cos_psi = np.sin(psi), np.cos(psi)
            # §2.2-2.3, hover airflow: alpha = pi/2 + s psi.
            sin_a, cos_a = cos_psi, -s * sin_psi
            alpha = math.pi / 2 + s * psi
            q = p["rho"] * p["s1"] * r4 * dphi * dphi
            c_t = np.where((alpha >= 0) & (alpha <= math.pi / 4), 0.4 * np.cos(2 * alpha) ** 2, 0.0)
            normal = q * 3.4 * sin_a + p["c_rot"] * p["rho"] * p["s2"] * r4 * s * dpsi * np.abs(dphi)
            tangential = q * c_t
            lift = normal * cos_a - tangential * sin_a
            drag = normal * sin_a + tangential * cos_a
            along_t = -s * drag
            krot = 10.0**logk
            defl = psi - psi0f
            ddpsi = (-p["b_psi"] * dpsi - krot * defl - s * z_cop * normal) / p["j_psi"]
            dlogk = wc * (math.log10(self.krot) - logk)
            dpsi0 = wc * (self.psi0 - psi0f)
            dk = krot * math.log(10) * dlogk
            dy[:, i], dy[:, i + 1], dy[:, i + 2], dy[:, i + 3] = dpsi, ddpsi, dlogk, dpsi0
            tau = -r_cop * along_t + p["j_phi"] * ddphi + p["b_phi"] * dphi
            power[:, side] = tau * dphi
            dy[:, E_IMP] += np.abs(krot * krot * dk / (8 * p["a2r6"]) + 0.5 * dk * defl * defl - krot * defl * dpsi0)
            # §3.2 geometry of the right wing; the left one mirrored in y.
            e_t = np.stack([cos_phi, sin_phi, np.zeros_like(phi)], axis=1)
            e_span = np.stack([sin_phi, -cos_phi, np.zeros_like(phi)], axis=1)
            e_chord = e_t * sin_psi[:, None] - np.array([0.0, 0.0, 1.0]) * cos_psi[:, None]
            cop = np.array([p["u0"], 0.0, p["h0"] + z_cop]) + r_cop * e_span + z_cop * e_chord
            f = e_t * along_t[:, None] + np.array([0.0, 0.0, 1.0]) * lift[:, None]
            if mirror < 0:
                cop = cop * np.array([1.0, -1.0, 1.0])
                f = f * np.array([1.0, -1.0, 1.0])
            force += f
            torque += np.cross(cop, f)
        gravity = np.einsum("bji,j->bi", rot, np.array([0.0, 0.0, -p["m_body"] * p["g"]]))
        speed = np.linalg.norm(v, axis=1, keepdims=True)
        dv = (force + gravity - p["b_v"] * speed * v) / p["m_body"] - np.cross(om, v)
        j = np.array([p["j_roll"], p["j_pitch"], p["j_yaw"]])
        dom = (torque - np.cross(om, om * j)) / j
        dy[:, POS : POS + 3] = np.einsum("bij,bj->bi", rot, v)
        dy[:, VEL : VEL + 3] = dv
        ox, oy, oz = om[:, 0], om[:, 1], om[:, 2]
        dy[:, QUAT] = 0.5 * (-qx * ox - qy * oy - qz * oz)
        dy[:, QUAT + 1] = 0.5 * (qw * ox + qy * oz - qz * oy)
        dy[:, QUAT + 2] = 0.5 * (qw * oy - qx * oz + qz * ox)
        dy[:, QUAT + 3] = 0.5 * (qw * oz + qx * oy - qy * ox)
        dy[:, OMEGA : OMEGA + 3] = dom
        dy[:, BIAS] = dbias
        return dy, power

    def step_cycle(self) -> None:
        """One stroke cycle, cut at the reversals into ``substeps_per_cycle`` substeps."""
        p = self.p
        period = 2 * math.pi / self.omega
        back_end = self.split * period
        lam = np.zeros(N)
        lam[OMEGA : OMEGA + 3] = [p["b_omega"] / p["j_roll"], p["b_omega"] / p["j_pitch"], p["b_omega"] / p["j_yaw"]]
        substeps = p["substeps_per_cycle"]
        for back, t0, t1 in ((True, 0.0, back_end), (False, back_end, period)):
            # Rust's f64::round (half away from zero), not Python's round (half to even).
            n = max(1, math.floor(substeps * (t1 - t0) / period + 0.5))
            h = (t1 - t0) / n
            coef = np.array([_etd(lam_i, h) for lam_i in lam]).T  # 6 x N
            e, e_half, q, f1, f2, f3 = coef
            omega_h = math.pi / (t1 - t0)
            y = self.y
            for k in range(n):
                t = t0 + k * h
                nu, pu = self._rates(t, y, back, t0, omega_h)
                a = e_half * y + q * nu
                na, pa = self._rates(t + 0.5 * h, a, back, t0, omega_h)
                b = e_half * y + q * na
                nb, pb = self._rates(t + 0.5 * h, b, back, t0, omega_h)
                c = e_half * a + q * (2 * nb - nu)
                nc, pc = self._rates(t + h, c, back, t0, omega_h)
                y = e * y + f1 * nu + 2 * f2 * (na + nb) + f3 * nc
                y[:, E_STROKE] += h * abs_simpson(pu, 0.5 * (pa + pb), pc).sum(axis=1)
                y[:, QUAT : QUAT + 4] /= np.linalg.norm(y[:, QUAT : QUAT + 4], axis=1, keepdims=True)
            self.y = y
