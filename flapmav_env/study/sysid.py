"""System identification of the impedance-controlled wing around hover (thesis §5.3.1,
Figs. 5.7-5.9), as data (``flapmav sysid``).

**The experiment.** One wing, body fixed, at hover (k_rot = k_op, psi0 = 0, the nominal
stroke), its two impedance commands moved at once by periodic multisines
(:func:`design`): δK = log10(k_rot / k_op) on the excited lines k ≡ 1 (mod 4) of the
multisine's period, and psi0 on the lines k ≡ 3 (mod 4). Every product of two excited
lines (the second-order distortion, such as psi0 -> lift, which is even in psi0) falls on
an even line, which nothing excites, so each excited line of each output carries the linear
response to one input alone, and one experiment gives all four transfer functions. The
lines are spaced logarithmically from ``f_min_hz`` to ``f_max_hz``, with random phases
(``seed``), and scaled so that the commands stay within the thesis's limits
(|δK| < 0.05, |psi0| < 0.1 rad). The core (``_core.cycle_response``) integrates the wing
through the impedance filter (as in flight) or around it, and records each stroke cycle's
average forces and commands.

**The estimate.** The sequences are sampled once a cycle (25 Hz at the nominal stroke, so
the lines stop below the Nyquist frequency of 12.5 Hz: a stroke-averaged force cannot
show faster motion). After ``settle_cycles``, the record holds ``periods`` whole periods
of the multisine; each period's DFT gives, at each excited line, the input's and the
output's spectra, and the empirical transfer function estimate (ETFE) is the ratio of their
cross-spectrum to the input's spectrum averaged over the periods: the smoothing is over
periods, with no leakage since every period is whole. The coherence comes from the same
averages. The input is each cycle's mean command, the output each cycle's mean force, in
body weights (bw) of one wing per unit of δK or per rad of psi0.

**The models.** Each channel is fitted with a first-order transfer function with a zero,
(K + K_r s) / (τ s + 1), in the frequency domain (:func:`fit_model`): K is the static gain,
K_r a gain on the input's rate, and τ the pole, which the impedance filter puts at its 10 Hz
corner. The wing's own pitch dynamics (about 1 krad/s, MODEL.md §2.5) are far faster than
any line, so this order suffices; the fit error says how much it misses. The thesis
identified with subspace methods (N4SID); a fit in the frequency domain of the lowest order
that has the filter's pole and a rate term is the simplest model that can show or refute
what it claims (gains near 0 dB, the filter's corner, the cross terms' size), without a
dependency.

**The check.** :func:`static_slopes` gives the slopes of the static maps at hover by
central differences of the stroke averages (what ``flapmav forces`` computes); the
identified gains at the lowest lines should agree with them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _core

if TYPE_CHECKING:
    from typing import Self

#: The four channels: (name, input, output), the input a command, the output a force.
CHANNELS = (
    ("G_ZK", "delta_k", "lift_N"),
    ("G_XPsi", "psi0", "thrust_N"),
    ("dZ_Psi", "psi0", "lift_N"),
    ("dX_K", "delta_k", "thrust_N"),
)
#: The columns of sysid.csv.
COLUMNS = (
    "filter",
    "channel",
    "frequency_hz",
    "magnitude_db",
    "phase_deg",
    "coherence",
    "gain_bw",
    "real_bw",
    "imag_bw",
)
#: The columns of sysid_models.csv.
MODEL_COLUMNS = (
    "filter",
    "channel",
    "gain_bw",
    "gain_db",
    "rate_gain_bw_s",
    "tau_s",
    "corner_hz",
    "fit_error_percent",
    "static_slope_bw",
    "gain_vs_static",
)


class SysidSetup(_core.SysidSetup):
    """The experiment (see the module docs): the core's ``SysidSetup`` (``flapmav_core::study``),
    whose field table holds every setting's unit, meaning, default and allowed range
    (``SysidSetup.fields()``).

    ``SysidSetup(**settings)`` starts from the defaults and refuses an unknown name, a wrong
    type, a value out of its range or a combination that the core's rules refuse
    (``f_min_hz`` not below ``f_max_hz``; more recorded cycles, ``periods *
    period_cycles``, than one response records) by name; the settings are read as
    attributes, and ``to_dict()``, ``replace()``, ``==`` and ``repr()`` come with the core's
    class. A setup is immutable."""

    __slots__ = ()

    def replace(self, **changes: Any) -> Self:
        """A copy with some settings changed."""
        return type(self)(**{**self.to_dict(), **changes})


@dataclass(frozen=True)
class Design:
    """A multisine pair: the excited harmonics of the period and the sines of each input
    (rows of amplitude, frequency_hz, phase, as ``_core.cycle_response`` takes them)."""

    period_s: float
    delta_k_lines: np.ndarray
    psi0_lines: np.ndarray
    delta_k: np.ndarray
    psi0: np.ndarray


def _lines(setup: SysidSetup, period_s: float, residue: int) -> np.ndarray:
    """Harmonics k ≡ residue (mod 4), about log-spaced over [f_min, f_max], distinct."""
    k_min = max(1, math.ceil(setup.f_min_hz * period_s))
    k_max = math.floor(setup.f_max_hz * period_s)
    wanted = np.geomspace(k_min, k_max, setup.lines)
    chosen: list[int] = []
    for k in wanted:
        k = int(round((k - residue) / 4)) * 4 + residue
        while k < k_min or k in chosen:
            k += 4
        if k <= k_max:
            chosen.append(k)
    if len(chosen) < 2:
        raise ValueError(
            f"too few lines between f_min_hz = {setup.f_min_hz} and f_max_hz = {setup.f_max_hz} for a period of {period_s:g} s: lengthen period_cycles"
        )
    return np.array(sorted(set(chosen)))


def _sines(lines: np.ndarray, period_s: float, peak: float, rng: np.random.Generator, samples: int) -> np.ndarray:
    phases = rng.uniform(0, 2 * math.pi, len(lines))
    freqs = lines / period_s
    t = np.arange(samples) * (period_s / samples)
    signal = np.sin(2 * math.pi * np.outer(t, freqs) + phases).sum(axis=1)
    # The finely sampled peak (64 samples a stroke cycle) scaled to 98 % of the limit: what
    # falls between the samples exceeds it by far less than the margin.
    amplitude = 0.98 * peak / np.abs(signal).max()
    return np.column_stack([np.full(len(lines), amplitude), freqs, phases])


def design(setup: SysidSetup, params: _core.Params) -> Design:
    """The multisines of ``setup`` for the stroke of ``params``. Their lines must stay below
    half the stroke frequency, the Nyquist frequency of once-a-cycle averages."""
    nyquist_hz = params.stroke_omega / (4 * math.pi)
    if setup.f_max_hz >= nyquist_hz:
        raise ValueError(
            f"f_max_hz = {setup.f_max_hz} must be below {nyquist_hz:g} Hz, half the stroke frequency (the stroke averages are sampled once a cycle)"
        )
    period_s = setup.period_cycles * 2 * math.pi / params.stroke_omega
    rng = np.random.default_rng(setup.seed)
    k_lines, p_lines = _lines(setup, period_s, 1), _lines(setup, period_s, 3)
    samples = 64 * setup.period_cycles
    return Design(
        period_s,
        k_lines,
        p_lines,
        _sines(k_lines, period_s, setup.delta_k_amplitude, rng, samples),
        _sines(p_lines, period_s, setup.psi0_amplitude, rng, samples),
    )


def run(setup: SysidSetup, params: _core.Params, filter: bool) -> dict[str, np.ndarray]:
    """The per-cycle record of the experiment: ``periods * period_cycles`` cycles after
    ``settle_cycles`` (``_core.cycle_response``'s fields)."""
    d = design(setup, params)
    k_op = _core.trim(params).k_op
    return _core.cycle_response(
        k_op,
        0.0,
        cycles=setup.periods * setup.period_cycles,
        settle_cycles=setup.settle_cycles,
        filter=filter,
        moving=False,
        delta_k=d.delta_k,
        psi0_sines=d.psi0,
        params=params,
    )


def etfe(
    record: dict[str, np.ndarray], setup: SysidSetup, d: Design, params: _core.Params
) -> dict[str, dict[str, np.ndarray]]:
    """The ETFE of each channel at its input's lines: frequency (Hz), the complex gain (bw
    of one wing per unit input) and the coherence, averaged over the periods."""
    n, m = setup.period_cycles, setup.periods
    cycle_s = 2 * math.pi / params.stroke_omega
    weight = params.weight_N
    spectra = {}
    for key in ("delta_k", "psi0", "lift_N", "thrust_N"):
        x = np.asarray(record[key]).reshape(m, n)
        if key.endswith("_N"):
            x = x / weight
        spectra[key] = np.fft.rfft(x - x.mean(), axis=1)  # one DFT per period
    out = {}
    for name, u_key, y_key in CHANNELS:
        lines = d.delta_k_lines if u_key == "delta_k" else d.psi0_lines
        u, y = spectra[u_key][:, lines], spectra[y_key][:, lines]
        suu = (np.abs(u) ** 2).mean(axis=0)
        syy = (np.abs(y) ** 2).mean(axis=0)
        syu = (y * np.conj(u)).mean(axis=0)
        out[name] = {
            "frequency_hz": lines / (n * cycle_s),
            "gain": syu / suu,
            "coherence": np.abs(syu) ** 2 / (suu * syy) if np.all(syy > 0) else np.zeros_like(suu),
        }
    return out


def fit_model(frequency_hz: np.ndarray, gain: np.ndarray) -> dict[str, float]:
    """(K + K_r s) / (τ s + 1) fitted to the complex ``gain`` at ``frequency_hz`` by least
    squares: K (the static gain) and K_r (the gain on the input's rate) are linear for each
    τ, and τ is found by a log-spaced search over [1e-5, 10] s refined by golden sections.
    Returns K, K_r, τ, the pole's corner 1/(2πτ) (Hz) and the fit error
    100 % · ‖G − Ĝ‖ / ‖G‖ over the lines."""
    w = 2 * math.pi * np.asarray(frequency_hz)
    g = np.asarray(gain)

    def best(tau: float) -> tuple[float, float, float]:
        den = 1.0 + 1j * w * tau
        basis = np.column_stack([1.0 / den, 1j * w / den])
        a = np.vstack([basis.real, basis.imag])
        b = np.concatenate([g.real, g.imag])
        (k, k_rate), *_ = np.linalg.lstsq(a, b, rcond=None)
        return float(np.linalg.norm(g - basis @ np.array([k, k_rate]))), float(k), float(k_rate)

    taus = np.geomspace(1e-5, 10.0, 121)
    errors = [best(t)[0] for t in taus]
    i = int(np.argmin(errors))
    lo, hi = math.log(taus[max(i - 1, 0)]), math.log(taus[min(i + 1, len(taus) - 1)])
    phi = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        a, b = hi - phi * (hi - lo), lo + phi * (hi - lo)
        if best(math.exp(a))[0] < best(math.exp(b))[0]:
            hi = b
        else:
            lo = a
    tau = math.exp(0.5 * (lo + hi))
    err, k, k_rate = best(tau)
    return {
        "gain_bw": k,
        "rate_gain_bw_s": k_rate,
        "tau_s": tau,
        "corner_hz": 1 / (2 * math.pi * tau),
        "fit_error_percent": 100.0 * err / float(np.linalg.norm(g)),
    }


def static_slopes(params: _core.Params, h: float = 1e-3) -> dict[str, float]:
    """The slopes of the static maps at hover (bw of one wing per unit input), by central
    differences of the stroke averages: d lift / d δK, d thrust / d psi0, and the cross
    terms d lift / d psi0 and d thrust / d δK."""
    k_op = _core.trim(params).k_op
    weight = params.weight_N

    def avg(dk: float, psi0: float) -> Any:
        return _core.stroke_average(k_op * 10.0**dk, psi0, params=params)

    dk_plus, dk_minus = avg(h, 0.0), avg(-h, 0.0)
    p_plus, p_minus = avg(0.0, h), avg(0.0, -h)
    return {
        "G_ZK": (dk_plus.lift_N - dk_minus.lift_N) / (2 * h * weight),
        "G_XPsi": (p_plus.thrust_N - p_minus.thrust_N) / (2 * h * weight),
        "dZ_Psi": (p_plus.lift_N - p_minus.lift_N) / (2 * h * weight),
        "dX_K": (dk_plus.thrust_N - dk_minus.thrust_N) / (2 * h * weight),
    }


def identify(
    setup: SysidSetup, params: _core.Params, filters: tuple[bool, ...] = (True, False)
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The experiment with and without the filter: the rows of sysid.csv (per line) and of
    sysid_models.csv (per channel: the first-order fit, beside the static slope)."""
    d = design(setup, params)
    static = static_slopes(params)
    lines: list[dict[str, Any]] = []
    models: list[dict[str, Any]] = []
    for filtered in filters:
        name = "on" if filtered else "bypassed"
        estimates = etfe(run(setup, params, filtered), setup, d, params)
        for channel, e in estimates.items():
            for f, g, c in zip(e["frequency_hz"], e["gain"], e["coherence"]):
                lines.append(
                    {
                        "filter": name,
                        "channel": channel,
                        "frequency_hz": float(f),
                        "magnitude_db": 20 * math.log10(abs(g)) if abs(g) > 0 else None,
                        "phase_deg": math.degrees(float(np.angle(g))),
                        "coherence": float(c),
                        "gain_bw": float(abs(g)),
                        "real_bw": float(g.real),
                        "imag_bw": float(g.imag),
                    }
                )
            fit = fit_model(e["frequency_hz"], e["gain"])
            models.append(
                {
                    "filter": name,
                    "channel": channel,
                    **fit,
                    "gain_db": 20 * math.log10(abs(fit["gain_bw"])) if fit["gain_bw"] != 0 else None,
                    "static_slope_bw": static[channel],
                    # A ratio only where the static slope is not zero by symmetry (the cross terms at hover).
                    "gain_vs_static": fit["gain_bw"] / static[channel] if abs(static[channel]) > 1e-6 else None,
                }
            )
    return lines, models


def models_markdown(models: Sequence[dict[str, Any]], setup: SysidSetup) -> str:
    """The table of the model's results page: each channel's fitted model beside the static slope."""
    lines = [
        "| channel | filter | K (bw per unit) | K (dB) | static slope | K / static | K_r (bw·s per unit) | pole (Hz) | fit error |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m in models:
        ratio = "—" if m["gain_vs_static"] is None else f"{m['gain_vs_static']:.4f}"
        pole = f"{m['corner_hz']:.2f}" if m["corner_hz"] < 1000 else "> 1000"
        lines.append(
            f"| {m['channel']} | {m['filter']} | {m['gain_bw']:+.4f} | {m['gain_db']:.1f} | {m['static_slope_bw'] + 0.0:+.4f} | {ratio} | "
            f"{m['rate_gain_bw_s']:+.4f} | {pole} | {m['fit_error_percent']:.1f} % |"
        )
    lines += [
        "",
        f"Inputs: δK = log10(k_rot / k_op) (1) and ψ0 (rad); outputs: lift and thrust of one wing (bw). Multisines of "
        f"{setup.lines} lines each, {setup.f_min_hz:g} to {setup.f_max_hz:g} Hz, peaks {setup.delta_k_amplitude:g} and "
        f"{setup.psi0_amplitude:g} rad, {setup.periods} periods of {setup.period_cycles} cycles. Model: (K + K_r s) / (τ s + 1).",
        "",
    ]
    return "\n".join(lines)
