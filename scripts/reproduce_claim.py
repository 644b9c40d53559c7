"""The abstract's claim, that the integrated controller outperforms stand-alone braking
(``abs``) and stand-alone steering (``steer``): the claim's table rows and the verdict
generated from the runs, measure by measure, for docs/paper-reproduction.md.
"""

from __future__ import annotations

from reproduce_runs import CONTROL_SIDESLIP_DEG, f, pct

from abgs_ros.model.params import MODES

SCENARIOS = ("straight_dry", "brake_in_turn_dry", "split_mu")
#: (metrics key, name in the text, unit, decimals); smaller is better for each
MEASURES = (
    ("stopping_distance_m", "stopping distance", "m", 1),
    ("path_deviation_m", "path deviation", "m", 2),
    ("heading_change_deg", "heading change", "deg", 1),
    ("max_sideslip_deg", "largest sideslip", "deg", 1),
)


def controlled(m: dict) -> bool:
    """The car stopped and never slid sideways beyond CONTROL_SIDESLIP_DEG."""
    return bool(m.get("stopped")) and (m.get("max_sideslip_deg") or 0.0) < CONTROL_SIDESLIP_DEG


def claim(results) -> tuple[list[str], dict]:
    """Table rows and the generated verdict for the abstract's claim."""
    rows, sentences = [], []
    per_scenario: dict[str, dict] = {}
    losses: list[str] = []
    soft: list[str] = []  # worse only than a car that lost control
    for sc in SCENARIOS:
        rows += _rows(results, sc)
        if not all((sc, m) in results for m in ("abs", "steer", "integrated")):
            continue
        tally, parts = _compare(results, sc, losses, soft)
        per_scenario[sc] = tally
        sentences.append(f"**{sc}**, integrated: " + "; ".join(parts) + ".")
    short, long_ = _verdict(results, per_scenario, losses, soft)
    return rows, {"short": short, "long": long_, "sentences": sentences}


def _rows(results, sc: str) -> list[str]:
    """The claim table's row of every mode run on ``sc``."""
    rows = []
    for mode in (m for m in MODES if (sc, m) in results):
        m = results[(sc, mode)][0]
        ok = controlled(m)
        rows.append(
            f"| {sc} | {mode} | {f(m.get('stopping_distance_m'))} | "
            f"{f(m.get('stopping_time_s'))} | {f(m.get('braking_efficiency'), 3)} | "
            f"{f(m.get('path_deviation_m'), 3)} | {f(m.get('heading_change_deg'))} | "
            f"{f(m.get('max_sideslip_deg'))} | {'yes' if ok else 'no'} |"
        )
    return rows


def _compare(results, sc: str, losses: list[str], soft: list[str]) -> tuple[dict, list[str]]:
    """Integrated against the better of abs and steer on each measure of ``sc``: the tally
    of wins, ties and losses and a phrase per measure; each loss is added to ``losses``
    (or to ``soft`` when the better mode lost control)."""
    integ = results[(sc, "integrated")][0]
    tally = {"win": 0, "tie": 0, "loss": 0, "soft": 0}
    parts = []
    for key, name, unit, d in MEASURES:
        vi = integ.get(key)
        others = {m: results[(sc, m)][0].get(key) for m in ("abs", "steer")}
        if vi is None or any(v is None for v in others.values()):
            continue
        best = min(others, key=others.get)
        tol = max(1e-3, 0.005 * abs(others[best]))  # within 0.5 % (or 0.001) is a tie
        if abs(vi - others[best]) <= tol:
            state = "tie"
        elif vi < others[best]:
            state = "win"
        else:
            better = results[(sc, best)][0]
            text = (
                f"{name} on {sc} ({f(vi, d)} {unit} against {f(others[best], d)} {unit} for "
                f"{best}, {f(pct(vi, others[best]) if others[best] else float('inf'), 0)} "
                "% more)"
            )
            if controlled(better) or not controlled(integ):
                state = "loss"
                losses.append(text)
            else:
                state = "soft"
                soft.append(
                    text + f", but {best} lost control (sideslip up to "
                    f"{f(better.get('max_sideslip_deg'), 0)}°, heading change "
                    f"{f(better.get('heading_change_deg'), 0)}°)"
                )
        tally[state] += 1
        label = {
            "win": "better than both",
            "tie": "tied",
            "loss": "worse",
            "soft": f"worse than {best}, which lost control",
        }[state]
        parts.append(
            f"{name} {f(vi, d)} {unit} against {f(others['abs'], d)} (abs) and "
            f"{f(others['steer'], d)} (steer): {label}"
        )
    return tally, parts


def _verdict(results, per_scenario: dict, losses: list[str], soft: list[str]) -> tuple[str, str]:
    """(short, long) verdict over every scenario's tally."""
    wins = sum(t["win"] for t in per_scenario.values())
    ties = sum(t["tie"] for t in per_scenario.values())
    total = wins + ties + len(losses) + len(soft)
    short = (
        f"integrated better than both on {wins} of {total} comparisons, tied on {ties}, "
        f"worse on {len(losses)}"
        + (f" (and on {len(soft)} more only than a car that lost control)" if soft else "")
    )
    holds = [sc for sc, t in per_scenario.items() if t["win"] and not t["loss"]]
    mixed = [sc for sc, t in per_scenario.items() if t["win"] and t["loss"]]
    no_gain = [sc for sc, t in per_scenario.items() if not t["win"]]
    long_ = (
        f"over {', '.join(per_scenario)} and the four measures above, the integrated mode "
        f"is better than both stand-alone modes in {wins} of {total} comparisons, ties in "
        f"{ties} and is worse in {len(losses) + len(soft)}."
    )
    if losses:
        long_ += " Worse: " + "; ".join(losses) + "."
    if soft:
        long_ += (
            " Worse only than a car that lost control (a spinning car can stay near the "
            "line while facing the wrong way): " + "; ".join(soft) + "."
        )
    long_ += (
        " The claim holds on "
        + (", ".join(holds) if holds else "no scenario")
        + (f"; it is mixed on {', '.join(mixed)}" if mixed else "")
        + (
            f"; there is no gain on {', '.join(no_gain)} (nothing for the steering to do: "
            "the integrated mode equals abs there)"
            if no_gain
            else ""
        )
        + "."
    )
    si, sa = results.get(("split_mu", "integrated")), results.get(("split_mu", "abs"))
    if si and sa and si[0].get("stopping_distance_m") and sa[0].get("stopping_distance_m"):
        si, sa = si[0], sa[0]
        long_ += (
            f" On split-μ the integrated car stops in {f(si['stopping_distance_m'], 1)} m "
            f"with a heading change of {f(si['heading_change_deg'], 1)}°, against "
            f"{f(sa['stopping_distance_m'], 1)} m and {f(sa['heading_change_deg'], 1)}° "
            "for ABS alone."
        )
    return short, long_
