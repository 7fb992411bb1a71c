"""Table I and its rough rows in words: the cells' texts, a run's end in a cell's words,
and the Markdown the terminal prints (the report draws the same `grid_table`)."""

from __future__ import annotations

import math
from typing import Any

# the paper's Table I cells and the row labels: one source, with the report
from ..reporting.study import LABELS
from ..reporting.study import PAPER_TABLE1 as PAPER

SHORT_FAILURES = {  # the simulator's failure reasons, in a table cell's words
    "main body closer": "body low", "|phi| > 90": "pitched over", "leg shorter": "leg short",
    "leg longer": "leg long", "inconsistent contact": "inconsistent contact",
    "Zeno": "Zeno", "non-finite": "non-finite state",
}


def short_failure(row: dict[str, Any]) -> str:
    """A run's end in a table cell's words: the fall's cause, "error", or "too slow" for a
    run that hopped the whole time below the survival speed."""
    if row["status"] == "error":
        return "error"
    if row["status"] == "ok":
        return "too slow"
    why = row["failure_reason"]
    return next((v for k, v in SHORT_FAILURES.items() if why.startswith(k)), why)


def fmt(v: float | None, nd: int = 2) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{nd}f}"


def format_table(t1: dict[str, Any]) -> str:
    """Table I as Markdown (measured beside the paper's)."""
    scs = [str(s) for s in t1["scenarios"]]
    lines = ["| row | mu | " + " | ".join(f"scenario {s}" for s in scs) + " |",
             "|---|---|" + "---|" * len(scs)]
    for r in t1["rows"]:
        lines.append(f"| {r['label']} | {r['mu']:g} | "
                     + " | ".join(r["cells"][s]["text"] for s in scs) + " |")
    lines.append("| paper (no slip) | - | " + " | ".join("" for _ in scs) + " |")
    for key in PAPER:
        lines.append(f"| {LABELS[key]} | paper | "
                     + " | ".join(PAPER[key].get(s, "-") for s in scs) + " |")
    return "\n".join(lines)


def grid_table(grid: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Table I's rough rows as (header, rows): per scenario, controller and join, the
    largest sigma survived at each friction and the share of landings outside the friction
    cone there (and where the bracket failed). The terminal's table and the report's."""
    mus = sorted({c["friction_mu"] for c in grid})
    head = ["scenario", "controller", "join"] + [
        "pinned foot" if not math.isfinite(m) else f"mu = {m:g}" for m in mus]
    by = {(c["scenario"], c["controller"], c["join"], c["friction_mu"]): c for c in grid}
    rows = [[str(sc), ctl, join] + [grid_cell_text(by[(sc, ctl, join, m)])
                                    if (sc, ctl, join, m) in by else "-" for m in mus]
            for sc, ctl, join in dict.fromkeys((c["scenario"], c["controller"], c["join"])
                                               for c in grid)]
    return head, rows


def format_rough_grid(grid: list[dict[str, Any]]) -> str:
    """`grid_table` as Markdown."""
    head, rows = grid_table(grid)
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(r) + " |" for r in rows])


def grid_cell_text(c: dict[str, Any]) -> str:
    """One cell of the rough grid in words (the terminal's table and the report's)."""
    if c["censored"] == "safe end fails":
        return "none: falls on smooth ground"
    if c["censored"] == "unsafe end survives":
        text = f">= {c['sigma_cm']:g} cm (the whole range)"
    else:
        text = f"{c['sigma_cm']:.2f} cm"
    pct = c["at"]["landings_outside_cone_pct"]
    if pct is not None and c["sigma_cm"]:
        text += f" ({pct:.0f} % of landings outside the cone)"
    f = c["at_failing"]
    if c["failing_sigma_cm"] is not None and f["runs"]:
        falls = ", ".join(f"{k} {v}" for k, v in sorted(f["falls"].items()))
        out = ("" if f["landings_outside_cone_pct"] is None
               else f"{f['landings_outside_cone_pct']:.0f} % outside, ")
        text += (f"; at {c['failing_sigma_cm']:.2f} cm {out}{f['survived']}/{f['runs']} "
                 f"survive" + (f" ({falls})" if falls else ""))
    return text


