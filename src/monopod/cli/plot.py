"""`monopod plot RESULT`: the time plot of a result (or a window of it) as a PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..io import check_output_file
from ._args import check_window, range_type


def add_parser(sub) -> argparse.ArgumentParser:
    sp = sub.add_parser(
        "plot", help="plot a result (or a time window of it) as a PNG",
        description="Plot body motion, joints, actuator efforts with their limits, contact "
        "force, energy and motor power of a result.npz, in SI units.")
    sp.add_argument("result", help="result .npz file")
    sp.add_argument("--out", metavar="FILE.png",
                    help="PNG path (default: RESULT with .png, or _START-ENDs.png for a window)")
    sp.add_argument("--start", type=range_type("--start", 0, 1e5, "s"), default=0.0,
                    metavar="S", help="from this time [s] (default 0)")
    sp.add_argument("--end", type=range_type("--end", 0, 1e5, "s"), default=None, metavar="S",
                    help="up to this time [s] (default: the end of the run)")
    sp.set_defaults(func=run)
    return sp


def run(a: argparse.Namespace) -> int:
    from ..simulator import SimulationResult

    src = Path(a.result)
    if a.out:
        out = Path(a.out)
    elif a.start > 0 or a.end is not None:
        end = "end" if a.end is None else f"{a.end:g}"
        out = src.with_name(f"{src.stem}_{a.start:g}-{end}s.png")
    else:
        out = src.with_suffix(".png")
    check_output_file("--out", out, ".png")
    r = SimulationResult.load(src)
    t_end = r.end_time * r.params.units.time_s
    check_window(a.start, a.end, t_end)
    from ..reporting import plot_result

    plot_result(r, out, start_s=a.start, end_s=a.end)
    print(f"wrote {out}")
    return 0
