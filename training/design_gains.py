"""Design the LQR gains of the MIM and SCFM baselines (MODEL.md §6) and write them into
rust/flapmav-core/config/flight.toml.

How the gains are found
-----------------------
1. The model's own slopes at hover, by central finite differences of the stroke averages
   (body fixed, both wings): lift per dK = log10(k_rot / k_op) and thrust per psi0 (MIM),
   lift per omega and thrust per split delta (SCFM).
2. A linear plant per axis, sampled at the controllers' rate (one command per stroke
   cycle, T = 2 pi / omega, held over the cycle: zero-order hold):
   - MIM:  e'' = (slope / m) u_f,  u_f' = 2 pi f_c (u - u_f)    (the 10 Hz impedance filter)
   - SCFM: e'' = (slope / m) u                                  (stroke commands act at once)
   Body drag vanishes at hover and is left out.
3. Discrete LQR (python-control's ``dlqr``) with the *same* weights for both controllers,
   written in physical units: position error ``--pos-m``, velocity error ``--vel-mps`` and
   control force ``--force-bw`` (body weights, the same for both controllers, converted to
   each one's input through its slope). Equal weights on an equal double-integrator give
   both controllers nearly the same closed loop, so they track the same references about
   equally well, which is how the thesis tuned them; what differs is the MIM filter lag.
4. The force feed-forward (``lift_ff``, ``thrust_ff``): the inverse of the same slopes,
   so that the lift and thrust that the pitch reference asks for (``control/allocation.rs``) are
   commanded before any error builds up.
5. The SCFM yaw gain gives the same yaw torque per radian of deviation as MIM's: the two
   wings set apart by +-u make a yaw torque in proportion to u times the thrust slope of
   one wing, so ``scfm_yaw = mim_yaw * thrust_per_psi0 / thrust_per_split``.
6. The pitch PD keeps the thesis's "10 + 0.05 s" (it is not an LQR design); the pitch
   reference's limit and thrust share, the steering deadband, MIM's yaw gain and roll
   attenuation (the thesis's eta), the limits of SCFM and the flight box are kept from
   the current file (chosen by simulation; see docs/results/flight.md).

Run ``python training/design_gains.py`` (after ``make build-all``: it needs python-control); ``--check`` only compares
with the committed file and fails if they differ (the test suite runs that).

From the identified models (thesis §5.3.1)
------------------------------------------
``--from-sysid sysid_models.csv --compare OUT.md`` designs MIM's two LQRs again, as the
thesis did, from the models ``flapmav sysid`` identified with the filter in the loop
(K + K_r s) / (τ s + 1), whose state takes the place of the filtered command, with the
same weights, and writes them beside today's design (from the static slopes and the
known 10 Hz filter) into OUT.md. The committed gains are not changed by it.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

import flapmav_env as fm
from flapmav_env.study.tables import write_versions

CONFIG = Path(__file__).resolve().parents[1] / "rust" / "flapmav-core" / "config" / "flight.toml"


def slopes(params: fm.Params) -> dict[str, float]:
    """Stroke-averaged force slopes of both wings together at hover (N per unit input)."""
    k_op = fm.trim(params).k_op
    h_dk, h_psi0, h_omega, h_split = 0.01, math.radians(0.5), 0.5, 0.005

    def both(**kw: float) -> fm.StrokeAverages:
        return fm.stroke_average(kw.pop("krot", k_op), kw.pop("psi0", 0.0), params=params, **kw)

    lift_dk = (both(krot=k_op * 10**h_dk).lift_N - both(krot=k_op * 10**-h_dk).lift_N) / (2 * h_dk)
    thrust_psi0 = (both(psi0=h_psi0).thrust_N - both(psi0=-h_psi0).thrust_N) / (2 * h_psi0)
    w0 = params.stroke_omega
    lift_omega = (both(omega=w0 + h_omega).lift_N - both(omega=w0 - h_omega).lift_N) / (2 * h_omega)
    thrust_split = (both(split=0.5 + h_split).thrust_N - both(split=0.5 - h_split).thrust_N) / (2 * h_split)
    return {
        "k_op": k_op,
        "lift_per_dK": 2 * lift_dk,
        "thrust_per_psi0": 2 * thrust_psi0,
        "lift_per_omega": 2 * lift_omega,
        "thrust_per_split": 2 * thrust_split,
    }


def lqr_gain(
    slope: float, mass: float, period: float, filter_hz: float | None, q: np.ndarray, r_force: float
) -> np.ndarray:
    """Discrete LQR row for a double integrator driven through `slope` (and the filter)."""
    import control

    b = slope / mass
    if filter_hz is None:
        a_c = np.array([[0.0, 1.0], [0.0, 0.0]])
        b_c = np.array([[0.0], [b]])
        q_full = q
    else:
        wc = 2 * math.pi * filter_hz
        a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, b], [0.0, 0.0, -wc]])
        b_c = np.array([[0.0], [0.0], [wc]])
        q_full = np.diag([q[0, 0], q[1, 1], 0.0])
    sys_d = control.c2d(control.ss(a_c, b_c, np.eye(len(a_c)), 0), period, method="zoh")
    # The weight on the input is the weight on the force it makes.
    r = np.array([[r_force * slope**2]])
    k, _, _ = control.dlqr(sys_d.A, sys_d.B, q_full, r)
    return np.asarray(k).ravel()


def lqr_gain_identified(
    gain_n: float, rate_gain_n_s: float, tau_s: float, mass: float, period: float, q: np.ndarray, r_force: float
) -> np.ndarray:
    """Discrete LQR row over [e, e', x] for a double integrator driven by the identified
    force (K + K_r s) / (tau s + 1) of the command (K, K_r in N per unit input): x' = (u - x) / tau
    and F = (K - K_r / tau) x + (K_r / tau) u. The weight on the input is the weight on the
    static force it makes, as in :func:`lqr_gain`."""
    import control

    direct = rate_gain_n_s / tau_s
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, (gain_n - direct) / mass], [0.0, 0.0, -1.0 / tau_s]])
    b_c = np.array([[0.0], [direct / mass], [1.0 / tau_s]])
    sys_d = control.c2d(control.ss(a_c, b_c, np.eye(3), 0), period, method="zoh")
    k, _, _ = control.dlqr(sys_d.A, sys_d.B, np.diag([q[0, 0], q[1, 1], 0.0]), np.array([[r_force * gain_n**2]]))
    return np.asarray(k).ravel()


def identified(models_csv: Path, params: fm.Params) -> dict[str, tuple[float, float, float]]:
    """MIM's two identified channels with the filter in the loop, in N of both wings per
    unit input: (K, K_r, tau) for lift per dK and thrust per psi0."""
    import csv

    rows = {(r["filter"], r["channel"]): r for r in csv.DictReader(models_csv.open())}
    out = {}
    for name, channel in (("mim.lift", "G_ZK"), ("mim.thrust", "G_XPsi")):
        r = rows.get(("on", channel))
        if r is None:
            raise SystemExit(
                f"{models_csv}: no identified {channel} with the filter on (run flapmav sysid with --filter both or on)"
            )
        scale = 2 * params.weight_N  # bw of one wing -> N of both
        out[name] = (float(r["gain_bw"]) * scale, float(r["rate_gain_bw_s"]) * scale, float(r["tau_s"]))
    return out


def compare(params: fm.Params, models_csv: Path, pos_m: float, vel_mps: float, force_bw: float) -> str:
    """MIM's LQR rows from the identified models beside today's design (a Markdown table)."""
    today = design(params, pos_m, vel_mps, force_bw)
    q = np.diag([1 / pos_m**2, 1 / vel_mps**2])
    r_force = 1 / (force_bw * params.weight_N) ** 2
    period = 2 * math.pi / params.stroke_omega
    lines = [
        "| loop | design | plant (both wings) | gain on error | on its rate | on the third state | poles of the closed loop (abs) |",
        "|---|---|---|---:|---:|---:|---|",
    ]
    s = slopes(params)
    for name, (k, k_rate, tau) in identified(models_csv, params).items():
        slope = s["lift_per_dK"] if name == "mim.lift" else s["thrust_per_psi0"]
        static = np.array(today[name])
        ident = lqr_gain_identified(k, k_rate, tau, params.m_body, period, q, r_force)
        for label, plant, gain, poles in (
            (
                "static slopes",
                f"{slope:.4g} N per unit, 10 Hz filter",
                static,
                _poles_static(slope, params, period, static),
            ),
            (
                "identified",
                f"({k:.4g} {k_rate:+.3g} s) / ({tau:.4g} s + 1) N",
                ident,
                _poles_identified(k, k_rate, tau, params, period, ident),
            ),
        ):
            lines.append(
                f"| {name} | {label} | {plant} | {gain[0]:.5g} | {gain[1]:.5g} | {gain[2]:.5g} | {', '.join(f'{p:.3f}' for p in poles)} |"
            )
    lines += [
        "",
        f"Weights: --pos-m {pos_m} --vel-mps {vel_mps} --force-bw {force_bw}; one command a stroke cycle (T = {period * 1e3:.1f} ms), zero-order hold.",
        "",
    ]
    return "\n".join(lines)


def _closed_loop(a_c: np.ndarray, b_c: np.ndarray, period: float, gain: np.ndarray) -> list[float]:
    import control

    d = control.c2d(control.ss(a_c, b_c, np.eye(len(a_c)), 0), period, method="zoh")
    return sorted(abs(np.linalg.eigvals(d.A - d.B @ gain.reshape(1, -1))), reverse=True)


def _poles_static(slope: float, params: fm.Params, period: float, gain: np.ndarray) -> list[float]:
    wc = 2 * math.pi * params.impedance_filter_hz
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, slope / params.m_body], [0.0, 0.0, -wc]])
    return _closed_loop(a_c, np.array([[0.0], [0.0], [wc]]), period, gain)


def _poles_identified(
    k: float, k_rate: float, tau: float, params: fm.Params, period: float, gain: np.ndarray
) -> list[float]:
    direct = k_rate / tau
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, (k - direct) / params.m_body], [0.0, 0.0, -1.0 / tau]])
    return _closed_loop(a_c, np.array([[0.0], [direct / params.m_body], [1.0 / tau]]), period, gain)


def design(params: fm.Params, pos_m: float, vel_mps: float, force_bw: float) -> dict[str, list[float]]:
    s = slopes(params)
    q = np.diag([1 / pos_m**2, 1 / vel_mps**2])
    r_force = 1 / (force_bw * params.weight_N) ** 2
    period = 2 * math.pi / params.stroke_omega
    m = params.m_body
    f_c = params.impedance_filter_hz
    return {
        "mim.lift": lqr_gain(s["lift_per_dK"], m, period, f_c, q, r_force).tolist(),
        "mim.thrust": lqr_gain(s["thrust_per_psi0"], m, period, f_c, q, r_force).tolist(),
        "scfm.lift": lqr_gain(s["lift_per_omega"], m, period, None, q, r_force).tolist(),
        "scfm.thrust": lqr_gain(s["thrust_per_split"], m, period, None, q, r_force).tolist(),
        "mim.lift_ff": 1 / s["lift_per_dK"],
        "mim.thrust_ff": 1 / s["thrust_per_psi0"],
        "scfm.lift_ff": 1 / s["lift_per_omega"],
        "scfm.thrust_ff": 1 / s["thrust_per_split"],
        "yaw_ratio": s["thrust_per_psi0"] / s["thrust_per_split"],
        "_slopes": [s[k] for k in ("k_op", "lift_per_dK", "thrust_per_psi0", "lift_per_omega", "thrust_per_split")],
    }


def render(current: dict, gains: dict[str, list[float]], args: argparse.Namespace) -> str:
    """The flight.toml text with the new gains and everything else kept."""

    def row(values: list[float]) -> str:
        return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"

    k_op, l_dk, t_psi0, l_w, t_split = gains["_slopes"]
    pitch, steer, scfm, limits = current["pitch"], current["steer"], current["scfm"], current["limits"]
    return f"""# Controller gains and flight limits of flapmav's baseline controllers (MODEL.md §6).
#
# The LQR rows, the feed-forward slopes and steer.scfm_yaw are written by
# training/design_gains.py (from the model's own stroke-averaged slopes at hover); rerun it
# after changing the model instead of editing them. The [pitch] PD is the thesis's
# "10 + 0.05 s"; the other values were chosen by simulation (docs/results/flight.md). This file is
# the default that flapmav-core embeds; `flapmav fly --gains FILE` overrides it.
#
# Design: python training/design_gains.py --pos-m {args.pos_m} --vel-mps {args.vel_mps} --force-bw {args.force_bw}
# Slopes at hover (both wings): k_op = {k_op:.6g} N*m/rad; lift {l_dk:.6g} N per dK,
# thrust {t_psi0:.6g} N/rad of psi0, lift {l_w:.6g} N per rad/s of omega,
# thrust {t_split:.6g} N per unit split.

[pitch]
# Stroke bias from the pitch error (both controllers): beta = kp * (pitch - pitch_ref) + kd * pitch_rate.
kp = {pitch["kp"]!r}          # rad of stroke bias per rad of body pitch
kd = {pitch["kd"]!r}          # rad of stroke bias per rad/s of pitch rate
bias_max = {pitch["bias_max"]!r}   # |beta| limit, rad (15 deg)
ref_max = {pitch["ref_max"]!r}    # |pitch_ref| limit, rad (40 deg)
thrust_share = {pitch["thrust_share"]!r}   # share of the forward force asked for that thrust supplies; tilt gives the rest

[steer]
deadband = {steer["deadband"]!r}  # steer when the reference's bearing is off the heading line by more, rad (5 deg)
min_distance_m = {steer["min_distance_m"]!r}
yaw_share = {steer["yaw_share"]!r}    # at most this share of the psi0 (or split) range goes to yawing
mim_yaw = {steer["mim_yaw"]!r}      # rad of psi0 set apart per rad of deviation
mim_roll = {steer["mim_roll"]!r}   # |psi0| on the lower side divided by 1 + mim_roll * |roll|
mim_roll_dk = {steer["mim_roll_dk"]!r}   # dK set apart per rad of roll error, the lower side softer (off: not the thesis's)
mim_lateral = {steer["mim_lateral"]!r}   # roll_ref per m and per m/s of lateral error (off: not the thesis's)
mim_roll_max = {steer["mim_roll_max"]!r}   # |roll_ref| limit, rad (15 deg)
scfm_yaw = {steer["mim_yaw"] * gains["yaw_ratio"]:.6g}   # split set apart per rad of deviation: MIM's yaw torque

[mim]
# dK = log10(k_rot / k_op) = dK_ff - (lift . [Z - Z_ref, Zdot - Zdot_ref, dK_filtered - dK_ff]), units 1/m, s/m, 1.
lift = {row(gains["mim.lift"])}
# psi0 = psi0_ff - (thrust . [forward error, its rate, psi0_filtered - psi0_ff]), units rad/m, rad*s/m, 1.
thrust = {row(gains["mim.thrust"])}
lift_ff = {gains["mim.lift_ff"]:.6g}     # dK per N of lift beyond the weight
thrust_ff = {gains["mim.thrust_ff"]:.6g}   # rad of psi0 per N of thrust

[scfm]
# omega = omega_nominal + omega_ff - (lift . [Z - Z_ref, Zdot - Zdot_ref]), units rad/s per m, rad/s per m/s.
lift = {row(gains["scfm.lift"])}
# split = 0.5 + split_ff - (thrust . [forward error, its rate]), units 1/m, s/m.
thrust = {row(gains["scfm.thrust"])}
lift_ff = {gains["scfm.lift_ff"]:.6g}     # rad/s of omega per N of lift beyond the weight
thrust_ff = {gains["scfm.thrust_ff"]:.6g}   # split per N of thrust
omega_min = {scfm["omega_min"]!r}    # 28.6 pi rad/s
omega_max = {scfm["omega_max"]!r}    # 57 pi rad/s
split_min = {scfm["split_min"]!r}
split_max = {scfm["split_max"]!r}

[limits]
# A flight that strays from the reference by more than error_box_m along a world axis (the
# box moves with the reference), tilts further than max_tilt (rad) or produces a
# non-finite state has lost control, and ends there.
error_box_m = {limits["error_box_m"]!r}
max_tilt = {limits["max_tilt"]!r}   # 60 deg
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pos-m", type=float, default=0.02, help="LQR scale of the position error (m)")
    parser.add_argument("--vel-mps", type=float, default=0.15, help="LQR scale of the velocity error (m/s)")
    parser.add_argument("--force-bw", type=float, default=0.25, help="LQR scale of the control force (bw)")
    parser.add_argument("--out", type=Path, default=CONFIG, help="the flight config to write")
    parser.add_argument("--check", action="store_true", help="fail if the file differs from a fresh design")
    parser.add_argument(
        "--from-sysid",
        type=Path,
        metavar="CSV",
        help="also design MIM's LQRs from these identified models (flapmav sysid's sysid_models.csv)",
    )
    parser.add_argument(
        "--compare",
        type=Path,
        metavar="MD",
        help="with --from-sysid: write the two designs side by side here (the flight config is left alone)",
    )
    args = parser.parse_args(argv)
    if args.from_sysid is not None:
        if args.compare is None:
            parser.error("--from-sysid needs --compare OUT.md")
        table = compare(fm.Params(), args.from_sysid, args.pos_m, args.vel_mps, args.force_bw)
        args.compare.parent.mkdir(parents=True, exist_ok=True)
        args.compare.write_text(table)
        write_versions(args.compare.parent)
        print(table, end="")
        return 0
    current = tomllib.loads(CONFIG.read_text())
    if args.check:
        # Recover the design's arguments from the file's header, then redesign.
        header = next(line for line in CONFIG.read_text().splitlines() if line.startswith("# Design:"))
        args = parser.parse_args(header.split("design_gains.py", 1)[1].split() + ["--check"])
    text = render(current, design(fm.Params(), args.pos_m, args.vel_mps, args.force_bw), args)
    if args.check:
        if text != CONFIG.read_text():
            print(f"{CONFIG} is not what design_gains.py writes; rerun it", file=sys.stderr)
            return 1
        print(f"{CONFIG}: up to date")
        return 0
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
