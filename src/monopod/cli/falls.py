"""`monopod falls`: why scenarios 4 and 5 fall on rough ground, measured per fall.

Runs scenarios x joins x seeds (each scenario at its own sigma, default the paper's: 4.06 cm
for 4, 2.32 cm for 5), one run at a time, appending one JSON line per run to
OUT/falls.jsonl (a killed study resumes), and prints (and writes to OUT/falls.md) the two
Markdown tables of `experiments.falls.fall_tables`.
"""

from __future__ import annotations

import argparse
from datetime import UTC, datetime
from pathlib import Path

from ..control.tuned import packaged_tuned_help
from ..learning.policy import packaged_policies
from ._args import int_type, range_type


def _list(conv, name: str):
    def f(text: str):
        out = []
        for t in text.split(","):
            t = t.strip()
            if ".." in t:
                a, b = t.split("..", 1)
                lo, hi = conv(a), conv(b)
                if hi < lo:
                    raise argparse.ArgumentTypeError(f"{name}: a range a..b needs a <= b")
                out.extend(range(lo, hi + 1))
            elif t:
                out.append(conv(t))
        if not out:
            raise argparse.ArgumentTypeError(f"{name} needs at least one value")
        return out

    return f


def cmd_falls(a) -> int:
    from ..experiments.falls import fall_study, fall_tables

    if len(a.sigma_cm) not in (1, len(a.scenarios)):
        from ..errors import ParameterError

        raise ParameterError("--sigma-cm", a.sigma_cm, "needs one sigma, or one per scenario "
                             f"of --scenarios {a.scenarios}")
    sig = a.sigma_cm * len(a.scenarios) if len(a.sigma_cm) == 1 else a.sigma_cm
    mu = None if a.friction == float("inf") else a.friction
    tuned = None
    if a.controller != "tuned":
        if a.tuned_file is not None:
            from ..errors import ParameterError

            raise ParameterError("--tuned-file", a.tuned_file, "applies to --controller tuned")
    else:
        from ..control.tuned import tuned_preset

        tuned = {sc: tuned_preset(a.tuned_file, scenario=sc) for sc in a.scenarios}
    recs = fall_study(a.out, scenarios=a.scenarios, joins=a.join, seeds=a.seeds,
                      sigma_cm=dict(zip(a.scenarios, sig, strict=True)), mu=mu,
                      duration_s=a.duration, controller=a.controller, tuned=tuned,
                      policy=a.policy, progress=a.progress)
    cmd = a.command_line
    text = (f"Measured {datetime.now(UTC).strftime('%Y-%m-%d')} by `{cmd}` "
            f"(seeds {a.seeds[0]}..{a.seeds[-1]}, "
            + ("training seeds" if max(a.seeds) < 200 else "evaluation seeds"
               if min(a.seeds) >= 5000 else "seeds outside the tuning's split")
            + ").\n\n" + fall_tables(recs))
    Path(a.out, "falls.md").write_text(text)
    print(text)
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    sp = subparsers.add_parser(
        "falls", help="why scenarios 4 and 5 fall on rough ground (per-fall analysis)",
        description="Run scenarios 4 and 5 on rough ground and record, per fall: the cause, "
        "the slope of the landing face against the friction cone, the touch-down time error "
        "against the gait and the leg-length and pitch errors in the strides before the "
        "fall. Writes OUT/falls.jsonl (resumable) and OUT/falls.md. SI units.")
    sp.add_argument("--scenarios", type=_list(int_type("--scenarios", 4, 5), "--scenarios"),
                    default=[4, 5], help="scenarios, e.g. 4,5 (default)")
    sp.add_argument("--join", type=lambda s: [t.strip() for t in s.split(",") if t.strip()],
                    default=["linear"], help="rough ground's joins, e.g. linear,steps")
    sp.add_argument("--seeds", type=_list(int_type("--seeds", 0, 2**53 - 1), "--seeds"),
                    default=list(range(10)), help="terrain seeds, e.g. 0..9 (default)")
    sp.add_argument("--sigma-cm", type=_list_f(range_type("--sigma-cm", 0.0, 14.5, "cm",
                                                          lo_open=True)),
                    default=None, help="sigma per scenario [cm] (default 4.06,2.32: the "
                    "paper's)")
    sp.add_argument("--friction", type=range_type("--friction", 0.0, float("inf"),
                                                  lo_open=True), default=1.0, metavar="MU",
                    help="Coulomb friction (default 1; inf: the pinned foot)")
    sp.add_argument("--duration", type=range_type("--duration", 0.0, 1e5, "s", lo_open=True),
                    default=150.0, help="simulated time per run [s] (default 150)")
    sp.add_argument("--controller", choices=["paper", "tuned", "learned"], default="paper",
                    help="learned: a learned policy on scenario 5's task (--scenarios 5)")
    sp.add_argument("--policy", default=None, metavar="PATH",
                    help="--controller learned: a policy file or a packaged policy by name ("
                    + ", ".join(packaged_policies()) + "; default hopper_plain or "
                    "$MONOPOD_POLICY_FILE)")
    sp.add_argument("--tuned-file", default=None, metavar="PATH",
                    help="--controller tuned: the levers' file, or a packaged one by name: "
                    f"{packaged_tuned_help()}")
    sp.add_argument("--out", default="runs/falls", help="output folder")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)
    sp.set_defaults(func=_with_default_sigma)
    return sp


def _list_f(conv):
    def f(text: str):
        out = [conv(t.strip()) for t in text.split(",") if t.strip()]
        if not out:
            raise argparse.ArgumentTypeError("--sigma-cm needs at least one value")
        return out

    return f


def _with_default_sigma(a) -> int:
    from ..experiments.falls import JOINS, PAPER_SIGMA_CM

    for j in a.join:
        if j not in JOINS:
            from ..errors import ParameterError

            raise ParameterError("--join", j, f"must be one of {list(JOINS)}")
    if a.sigma_cm is None:
        a.sigma_cm = [PAPER_SIGMA_CM[s] for s in a.scenarios]
    return cmd_falls(a)
