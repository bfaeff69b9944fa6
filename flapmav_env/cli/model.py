"""``flapmav forces`` and ``flapmav trim``: the body-fixed model of one wing, and the hover trim."""

from __future__ import annotations

import argparse
import math

from .. import _core
from .common import load_params, print_result, rad


def cmd_forces(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    krot = args.krot if args.krot is not None else _core.trim(params).k_op
    omega = None if args.frequency_hz is None else 2 * math.pi * args.frequency_hz
    avg = _core.stroke_average(
        krot,
        rad(args.psi0_deg) or 0.0,
        bias=rad(args.bias_deg),
        amplitude=rad(args.amplitude_deg),
        omega=omega,
        split=args.split,
        params=params,
    )
    weight = params.weight_N
    print_result(
        {
            "krot": krot,
            "psi0_deg": args.psi0_deg or 0.0,
            "lift_N": avg.lift_N,
            "thrust_N": avg.thrust_N,
            "lateral_N": avg.lateral_N,
            "lift_bw": avg.lift_N / weight,
            "thrust_bw": avg.thrust_N / weight,
            "lateral_bw": avg.lateral_N / weight,
            "stroke_power_W": avg.stroke_power_W,
            "impedance_power_W": avg.impedance_power_W,
            "pitch_min_deg": math.degrees(avg.pitch_min),
            "pitch_max_deg": math.degrees(avg.pitch_max),
        },
        args.json,
    )


def cmd_trim(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    t = _core.trim(params)
    weight = params.weight_N
    print_result(
        {
            "k_op": t.k_op,
            "lift_N": t.lift_N,
            "lift_bw": t.lift_N / weight,
            "k_peak": t.k_peak,
            "peak_lift_N": t.peak_lift_N,
            "peak_lift_bw": t.peak_lift_N / weight,
        },
        args.json,
    )
