"""`monopod reproduce`: the paper's Table I (every cell measured, at mu = 1 and 3), the data
of Figs. 3-5 and robustness thresholds, into a study folder; then the report, when
`monopod.reporting.report` is installed. `--quick` is a smoke version (under 2 minutes)."""

from __future__ import annotations

import argparse

from ._args import int_type


def cmd_reproduce(a) -> int:
    from ..experiments.reproduce import reproduce
    from ..experiments.sweep import check_sweep_dir

    if a.scheduler and a.workers is not None:
        from ._args import UsageError

        raise UsageError("--workers has no effect with --scheduler (the cluster has its own "
                         "workers); leave it out")
    out = a.out or ("runs/reproduce-quick" if a.quick else "runs/reproduce")
    check_sweep_dir(out)
    command = a.command_line
    from dataclasses import replace

    from ..experiments.reproduce import Settings

    s = Settings.quick_settings() if a.quick else Settings()
    s = replace(s, table1=a.part in ("all", "table1"), rough_grid=a.part in ("all", "rough-grid"))
    reproduce(out, quick=a.quick, workers=a.workers, scheduler=a.scheduler, command=command,
              progress=a.progress, report=not a.no_report, settings=s)
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `monopod reproduce`."""
    sp = subparsers.add_parser(
        "reproduce", help="reproduce Table I and Figs. 3-5 of the paper (measured), in parallel",
        description="Measure every cell of the paper's Table I at friction mu = 1 and 3 "
        "(stability; largest rough sigma and the slope range by bisection; speed reached and "
        "tracked; energy per stride against the optimal gait), the data of Figs. 3-5 and the "
        "controller's robustness to sensor noise, delay, model mismatch and saturation; "
        "writes a study folder (study.json, runs.parquet, table1.json, fig3.npz, fig4.npz, "
        "fig5.parquet, robustness.json, rough_grid.json, animation/) and its report. "
        "Resumes an interrupted "
        "run in the same folder.")
    sp.add_argument("--quick", action="store_true",
                    help="smoke version: 15 s runs, 2 seeds, coarse bisection (under 2 min); "
                    "labelled quick in the study and the table")
    sp.add_argument("--out", default=None,
                    help="study folder (default runs/reproduce, or runs/reproduce-quick)")
    sp.add_argument("--workers", type=int_type("--workers", 1, 1024), default=None,
                    help="local worker processes (default: one per core)")
    sp.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="an existing dask scheduler (e.g. tcp://host:8786)")
    sp.add_argument("--part", choices=("all", "table1", "rough-grid"), default="all",
                    help="what to measure: Table I with Figs. 3-5 and the robustness "
                    "thresholds, the rough grid (scenarios 4 and 5, paper and tuned controller, "
                    "linear and steps join, mu 0.6, 1, 3 and the pinned foot, 20 evaluation "
                    "seeds from 5000, at least 18 surviving), or both (default: all)")
    sp.add_argument("--no-report", action="store_true", help="skip the HTML report")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on in a terminal)")
    sp.set_defaults(func=cmd_reproduce)
    return sp
