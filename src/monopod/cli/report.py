"""`monopod report STUDY`: one self-contained HTML page (and the PNG figures and a GIF) of a
study directory written by `monopod reproduce` or `monopod sweep`."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import options
from ._args import UsageError, range_type, remove_stale

GIF_SECONDS = 6.0  # default span of hopper.gif [s]


def add_parser(sub) -> argparse.ArgumentParser:
    sp = sub.add_parser(
        "report", help="write the HTML report (Table I, Figs. 3-5, runs, animation) of a study",
        description="Render a study directory (study.json, runs.parquet and whatever else "
        "`monopod reproduce` / `monopod sweep` wrote) into one self-contained HTML page, "
        "report.html (no network needed: inline figures and a browser animation), plus "
        "fig3.png, fig4.png, fig5.png and hopper.gif. All in SI units.")
    sp.add_argument("study", metavar="STUDY", help="study directory (holds study.json)")
    sp.add_argument("--out", metavar="DIR", default=None,
                    help="folder of the report (default: STUDY/report)")
    sp.add_argument("--anim-seconds", type=range_type("--anim-seconds", 0.04, 600, "s"),
                    default=30.0, metavar="S",
                    help="span of the browser animation from the run's start [s] (default 30)")
    sp.add_argument("--gif-seconds", type=range_type("--gif-seconds", 0.04, 120, "s"),
                    default=GIF_SECONDS, metavar="S", action=options.Typed,
                    help="span of the animated GIF [s] (default 6; about 0.1 s of work per "
                    "frame at 25 frames/s)")
    options.track(sp, "gif_seconds")
    sp.add_argument("--no-gif", action="store_true", help="skip hopper.gif (default off)")
    sp.set_defaults(func=run)
    return sp


def run(a: argparse.Namespace) -> int:
    from ..io import check_output_dir
    from ..reporting.report import REPORT_FILES, write_report
    from ..reporting.study import read_study_info

    if a.no_gif and options.typed(a, "gif_seconds"):
        raise UsageError("--gif-seconds has no effect with --no-gif; leave it out")
    read_study_info(a.study)  # a bad study is one message before anything else
    out = Path(a.study) / "report" if a.out is None else Path(a.out)
    check_output_dir("--out", out, REPORT_FILES)
    t0 = time.time()
    page = write_report(a.study, out, anim_seconds=a.anim_seconds,
                        gif_seconds=a.gif_seconds,
                        gif=not a.no_gif,
                        log=lambda m: print(f"monopod report: {m}", file=sys.stderr,
                                            flush=True))
    # the files of an earlier report that this one did not write (its GIF, a figure the
    # study no longer has) would stand beside the new page as if of it
    written = [p.name for p in page.parent.iterdir()
               if p.name in REPORT_FILES and p.stat().st_mtime >= t0 - 1.0]
    remove_stale(page.parent, REPORT_FILES, written)
    names = sorted(p.name for p in page.parent.iterdir() if p.name in REPORT_FILES)
    others = [n for n in names if n != "report.html"]
    print(f"wrote {page}" + (f" ({', '.join(others)} beside it)" if others else "")
          + f"; open it in a browser: file://{page.resolve()}")
    return 0
