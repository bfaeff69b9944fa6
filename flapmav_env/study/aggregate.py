"""Results over seeds, and the comparisons they support.

:func:`aggregate` turns the rows of :func:`flapmav_env.study.evaluation.score` into one row per
maneuver and agent, with the mean, a 95 % bootstrap confidence interval and the
interquartile mean (:mod:`flapmav_env.study.stats`) of the episode energy and of the RMS
tracking error:

- for a learned agent, over its **training seeds**: each policy's value is its mean over the
  evaluation seeds, so the interval says how much the result depends on the training run;
- for a baseline (one controller, no training), over the **evaluation seeds**: its
  interval only reflects the random initial states.

The comparisons, each a markdown table:

- :func:`markdown_table`: every agent on every maneuver, or, where the study pairs learned
  MIM with learned SCFM at one energy weight (agents ``PPO-MIM wX`` and ``PPO-SCFM wX``), that
  pair and both baselines;
- :func:`pareto_table`: every learned agent against each baseline, with the verdict of
  :func:`verdict`: does it **dominate** (less energy and less error, both intervals clear of
  the baseline's), trade one for the other, or neither;
- :func:`actuation_table`: learned MIM against learned SCFM at the same weight, beside the
  hand-tuned pair: does MIM's energy saving survive learning?
- :func:`best_table`: per maneuver, the best learned policy of each kind (:func:`kind`)
  against every baseline, and whether some learned policy dominates them all.

An episode that loses control is shorter, so its energy is not comparable: an agent that
loses control on a maneuver gets no verdict there.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .stats import bootstrap_ci, bootstrap_ratio, iqm

COLUMNS = (
    "maneuver",
    "agent",
    "training_seeds",
    "seeds",
    "energy_J",
    "energy_ci_low_J",
    "energy_ci_high_J",
    "energy_iqm_J",
    "rms_error_m",
    "rms_ci_low_m",
    "rms_ci_high_m",
    "rms_iqm_m",
    "mean_power_W",
    "max_error_m",
    "lost_control_rate",
)


def aggregate(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (maneuver, agent) of ``rows``, in their order (see the module docs)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["maneuver"], r["agent"]), []).append(r)
    out = []
    for (maneuver, agent), rs in groups.items():
        learned = rs[0]["training_seed"] is not None
        if learned:
            energy = [r["energy_J"] for r in rs]
            rms = [r["rms_error_m"] for r in rs]
        else:
            energy = [e for r in rs for e in r["energy_per_seed_J"]]
            rms = [e for r in rs for e in r["rms_per_seed_m"]]
        episodes = sum(r["seeds"] for r in rs)
        e_lo, e_hi = bootstrap_ci(energy)
        r_lo, r_hi = bootstrap_ci(rms)
        out.append(
            {
                "maneuver": maneuver,
                "agent": agent,
                "training_seeds": len(rs) if learned else 0,
                "seeds": rs[0]["seeds"],
                "energy_J": float(np.mean(energy)),
                "energy_ci_low_J": e_lo,
                "energy_ci_high_J": e_hi,
                "energy_iqm_J": iqm(energy),
                "rms_error_m": float(np.mean(rms)),
                "rms_ci_low_m": r_lo,
                "rms_ci_high_m": r_hi,
                "rms_iqm_m": iqm(rms),
                "mean_power_W": float(np.mean([r["mean_power_W"] for r in rs])),
                "max_error_m": float(np.mean([r["max_error_m"] for r in rs])),
                "lost_control_rate": sum(r["lost_control_rate"] * r["seeds"] for r in rs) / episodes,
                "_energies": energy,  # the values the interval is over (not a column)
            }
        )
    return out


def _side(a: dict[str, Any], b: dict[str, Any], quantity: str, unit: str) -> int:
    """-1 if ``a``'s interval of ``quantity`` lies below ``b``'s, +1 above, 0 if they overlap."""
    if a[f"{quantity}_ci_high_{unit}"] < b[f"{quantity}_ci_low_{unit}"]:
        return -1
    if a[f"{quantity}_ci_low_{unit}"] > b[f"{quantity}_ci_high_{unit}"]:
        return 1
    return 0


_VERDICTS = {
    (-1, -1): "dominates",
    (1, 1): "is dominated",
    (-1, 1): "trades: less energy, more error",
    (1, -1): "trades: less error, more energy",
    (-1, 0): "less energy, error within the CIs",
    (0, -1): "less error, energy within the CIs",
    (1, 0): "more energy, error within the CIs",
    (0, 1): "more error, energy within the CIs",
    (0, 0): "within the CIs on both",
}


def verdict(a: dict[str, Any], b: dict[str, Any]) -> str:
    """How aggregated row ``a`` compares with ``b`` on energy and RMS error, by their 95 %
    intervals: "dominates" when both of ``a``'s lie wholly below ``b``'s (see the module
    docs). Rows that lost control get no verdict."""
    for row, who in ((a, "it"), (b, "the other")):
        if row["lost_control_rate"] > 0:
            return f"none: {who} lost control in {row['lost_control_rate']:.0%} of episodes"
    return _VERDICTS[_side(a, b, "energy", "J"), _side(a, b, "rms", "m")]


def pairs(agg: Sequence[dict[str, Any]]) -> list[tuple[str, str]]:
    """The (learned MIM, learned SCFM) agents trained alike but for the actuation: names
    ``PPO-MIM<rest>`` and ``PPO-SCFM<rest>``, MIM's with its roll loop or not
    (``PPO-MIM+roll-residual``: SCFM has no roll loop to turn on)."""
    names = list(dict.fromkeys(r["agent"] for r in agg))
    found = []
    for n in names:
        if n.startswith("PPO-SCFM"):
            for mim in (n.replace("PPO-SCFM", "PPO-MIM", 1), n.replace("PPO-SCFM", "PPO-MIM+roll", 1)):
                if mim in names:
                    found.append((mim, n))
    return found


#: The kinds of learned policy, in the order :func:`best_table` shows them.
KINDS = ("generalist", "generalist, every regime", "specialist", "residual over MIM", "residual over SCFM")


def kind(agent: str, maneuvers: Sequence[str]) -> str:
    """The kind of learned policy a name of :func:`flapmav_env.study.evaluation.policy_name`
    is (one of :data:`KINDS`): a residual by its baseline, a specialist by its training
    maneuver (one of ``maneuvers``), the generalist of every regime by RandomRegimes."""
    if "-residual" in agent:
        return "residual over SCFM" if agent.startswith("PPO-SCFM") else "residual over MIM"
    if "(RandomRegimes" in agent:
        return "generalist, every regime"
    if any(f"({m}" in agent for m in maneuvers):
        return "specialist"
    return "generalist"


def _dominated(r: dict[str, Any], base: dict[str, dict[str, Any]]) -> int:
    return sum(verdict(r, b) == "dominates" for b in base.values())


def _against_header(columns: str, rule: str, names: Sequence[str]) -> list[str]:
    """A table's header: ``columns``, then a verdict column "against <name>" per baseline."""
    return ["| " + columns + " | " + " | ".join(f"against {n}" for n in names) + " |", rule + "---|" * len(names)]


def best_table(agg: Sequence[dict[str, Any]]) -> str:
    """Per maneuver, the best learned policy of each kind beside every baseline: the one
    that never lost control and dominates the most baselines, then the one of least RMS
    error; with the verdicts, and a count of the maneuvers where some learned policy
    dominates every baseline."""
    maneuvers = list(dict.fromkeys(r["maneuver"] for r in agg))
    names = list(dict.fromkeys(r["agent"] for r in agg if not r["training_seeds"]))
    lines = _against_header(
        "maneuver | kind | best policy | energy (J) [95 % CI] | RMS error (cm) [95 % CI]",
        "|---|---|---|---:|---:|",
        names,
    )
    dominating = []
    for m in maneuvers:
        base = _baselines(agg, m)
        for n in names:
            b = base[n]
            lines.append(
                f"| {m} | hand-tuned | {n} | {_ci(b, 'energy', 'J')} | {_ci(b, 'rms', 'm', 100.0, 2)} |"
                + " |" * len(names)
            )
        learned = [r for r in agg if r["maneuver"] == m and r["training_seeds"] and r["lost_control_rate"] == 0]
        every = False
        for k in KINDS:
            mine = [r for r in learned if kind(r["agent"], maneuvers) == k]
            if not mine:
                continue
            r = min(mine, key=lambda r: (-_dominated(r, base), r["rms_error_m"]))
            verdicts = {n: verdict(r, b) for n, b in base.items()}
            every |= all(v == "dominates" for v in verdicts.values())
            lines.append(
                f"| {m} | {k} | {r['agent']} | {_ci(r, 'energy', 'J')} | {_ci(r, 'rms', 'm', 100.0, 2)} | "
                + " | ".join(verdicts.get(n, "") for n in names)
                + " |"
            )
        if every:
            dominating.append(m)
    lines += [
        "",
        f"Some learned policy dominates every baseline on {len(dominating)} of {len(maneuvers)} maneuvers"
        + (f" ({', '.join(dominating)})." if dominating else "."),
        "",
        "Best of a kind: among its policies that lost control in no episode, the one that dominates the most "
        "baselines, then the one of least RMS error. Verdicts as in the Pareto table (95 % intervals over training "
        "seeds against the baseline's over evaluation seeds).",
    ]
    return "\n".join(lines) + "\n"


_MEAN = {"energy": "energy_J", "rms": "rms_error_m"}


def _ci(r: dict[str, Any], quantity: str, unit: str, scale: float = 1.0, digits: int = 3) -> str:
    mean, lo, hi = r[_MEAN[quantity]], r[f"{quantity}_ci_low_{unit}"], r[f"{quantity}_ci_high_{unit}"]
    return f"{mean * scale:.{digits}f} [{lo * scale:.{digits}f}, {hi * scale:.{digits}f}]"


def _runs(r: dict[str, Any]) -> str:
    return f"{r['training_seeds']} × {r['seeds']}" if r["training_seeds"] else f"{r['seeds']}"


def markdown_table(agg: Sequence[dict[str, Any]]) -> str:
    """Agents on every maneuver: the learned pairs of :func:`pairs` and the baselines where
    there are pairs, else every agent."""
    chosen = {a for pair in pairs(agg) for a in pair}
    rows = [r for r in agg if not chosen or r["agent"] in chosen or not r["training_seeds"]]
    lines = [
        "| maneuver | agent | runs | energy (J) [95 % CI] | energy IQM (J) | RMS error (cm) [95 % CI] | RMS IQM (cm) | max error (cm) | lost control |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['maneuver']} | {r['agent']} | {_runs(r)} | {_ci(r, 'energy', 'J')} | {r['energy_iqm_J']:.3f} "
            f"| {_ci(r, 'rms', 'm', 100.0, 2)} | {r['rms_iqm_m'] * 100:.2f} | {r['max_error_m'] * 100:.1f} "
            f"| {r['lost_control_rate'] * 100:.0f} % |"
        )
    lines += [
        "",
        "Runs: training seeds × evaluation seeds for a learned policy, whose interval is over its training seeds (each "
        "the mean of its evaluation seeds); evaluation seeds for a baseline, whose interval is over them. Intervals: "
        "95 % percentile bootstrap of the mean; IQM: the interquartile mean. Max error: each episode's largest, "
        "averaged over the episodes. An episode that loses control is shorter, and so is its energy.",
    ]
    return "\n".join(lines) + "\n"


def _baselines(agg: Sequence[dict[str, Any]], maneuver: str) -> dict[str, dict[str, Any]]:
    return {r["agent"]: r for r in agg if r["maneuver"] == maneuver and not r["training_seeds"]}


def pareto_table(agg: Sequence[dict[str, Any]]) -> str:
    """Every learned agent against every baseline, maneuver by maneuver, with
    :func:`verdict`; and a count of the verdicts."""
    names = list(dict.fromkeys(r["agent"] for r in agg if not r["training_seeds"]))
    lines = _against_header(
        "maneuver | policy | energy (J) [95 % CI] | RMS error (cm) [95 % CI] | lost control",
        "|---|---|---:|---:|---:|",
        names,
    )
    counts: dict[tuple[str, str], int] = {}
    for r in agg:
        if not r["training_seeds"]:
            continue
        base = _baselines(agg, r["maneuver"])
        verdicts = [verdict(r, base[n]) if n in base else "" for n in names]
        for n, v in zip(names, verdicts):
            key = (n, v.split(":")[0])
            counts[key] = counts.get(key, 0) + 1
        lines.append(
            f"| {r['maneuver']} | {r['agent']} | {_ci(r, 'energy', 'J')} | {_ci(r, 'rms', 'm', 100.0, 2)} "
            f"| {r['lost_control_rate'] * 100:.0f} % | " + " | ".join(verdicts) + " |"
        )
    lines += ["", "Verdicts, counted over the maneuvers and policies above:", ""]
    for n in names:
        parts = [f"{v} {c}" for (base, v), c in sorted(counts.items(), key=lambda kv: -kv[1]) if base == n]
        lines.append(f"- against {n}: " + "; ".join(parts))
    lines += [
        "",
        "A verdict compares 95 % intervals: a policy dominates a baseline where both its energy and its RMS error lie "
        'wholly below the baseline\'s. "Within the CIs": the intervals overlap. No verdict where either lost control '
        "(a shorter episode spends less).",
    ]
    return "\n".join(lines) + "\n"


def actuation_table(agg: Sequence[dict[str, Any]]) -> str:
    """Learned MIM against learned SCFM (the :func:`pairs`), beside MIM against SCFM: the
    energy saving 1 - E_MIM / E_SCFM of each, maneuver by maneuver. The learned saving's
    interval is the bootstrap interval of the ratio of the two groups' means (their
    training seeds resampled independently)."""
    lines = [
        "| maneuver | learned MIM | learned SCFM | energy (J), learned MIM / SCFM | saving of learned MIM [95 % CI] "
        "| saving of hand-tuned MIM | RMS error (cm), learned MIM / SCFM | RMS error (cm), MIM / SCFM |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    by = {(r["maneuver"], r["agent"]): r for r in agg}
    for mim, scfm in pairs(agg):
        for maneuver in dict.fromkeys(r["maneuver"] for r in agg):
            a, b = by.get((maneuver, mim)), by.get((maneuver, scfm))
            base = _baselines(agg, maneuver)
            if a is None or b is None or "MIM" not in base or "SCFM" not in base:
                continue
            hand = 1.0 - base["MIM"]["energy_J"] / base["SCFM"]["energy_J"]
            if a["lost_control_rate"] > 0 or b["lost_control_rate"] > 0:
                saving = (
                    "none: lost control ("
                    + ", ".join(
                        f"{n} {r['lost_control_rate']:.0%}"
                        for n, r in (("MIM", a), ("SCFM", b))
                        if r["lost_control_rate"] > 0
                    )
                    + ")"
                )
            else:
                ratio, lo, hi = bootstrap_ratio(a["_energies"], b["_energies"])
                saving = f"{1 - ratio:.1%} [{1 - hi:.1%}, {1 - lo:.1%}]"
            lines.append(
                f"| {maneuver} | {mim} | {scfm} | {a['energy_J']:.3f} / {b['energy_J']:.3f} | {saving} | {hand:.1%} "
                f"| {a['rms_error_m'] * 100:.2f} / {b['rms_error_m'] * 100:.2f} "
                f"| {base['MIM']['rms_error_m'] * 100:.2f} / {base['SCFM']['rms_error_m'] * 100:.2f} |"
            )
    lines += [
        "",
        "Saving: 1 - E_MIM / E_SCFM, positive where MIM spends less. No learned saving is given where either policy "
        "lost control.",
    ]
    return "\n".join(lines) + "\n"
