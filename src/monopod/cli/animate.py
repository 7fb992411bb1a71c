"""`monopod animate RESULT`: an animated GIF of a result written by `monopod simulate`."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..io import check_output_file
from ._args import check_window, range_type
from ._feedback import progress_bar


def add_parser(sub) -> argparse.ArgumentParser:
    sp = sub.add_parser(
        "animate", help="write an animated GIF of a result",
        description="Animate a result.npz written by `monopod simulate` (axes in cm).")
    sp.add_argument("result", help="result .npz file")
    sp.add_argument("--out", metavar="FILE.gif", help="GIF path (default: RESULT with .gif)")
    sp.add_argument("--fps", type=range_type("--fps", 1, 60, "frames/s"), default=25.0,
                    help="frames per second of the GIF (default 25)")
    sp.add_argument("--speedup", type=range_type("--speedup", 0.01, 100), default=1.0,
                    help="playback speed relative to physical time (default 1)")
    sp.add_argument("--start", type=range_type("--start", 0, 1e5, "s"), default=0.0,
                    metavar="S", help="first frame at this time [s] (default 0)")
    sp.add_argument("--end", type=range_type("--end", 0, 1e5, "s"), default=None, metavar="S",
                    help="last frame at this time [s] (default: the end of the run)")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on in a terminal)")
    sp.set_defaults(func=run)
    return sp


def run(a: argparse.Namespace) -> int:
    from ..simulator import SimulationResult

    out = Path(a.out) if a.out else Path(a.result).with_suffix(".gif")
    check_output_file("--out", out, ".gif")
    r = SimulationResult.load(a.result)
    t_end = r.end_time * r.params.units.time_s
    check_window(a.start, a.end, t_end)
    from ..reporting import animate
    from ..reporting.animation import frame_count

    end = t_end if a.end is None else min(a.end, t_end)
    n = frame_count(a.start, end, a.fps, a.speedup)
    print(f"monopod animate: {n} frames ({a.start:g} to {end:.2f} s at {a.fps:g} frames/s, "
          f"speedup {a.speedup:g}) into {out}", flush=True)
    log_rate = float(r.meta.get("log_rate_hz", r.meta.get("control_rate_hz", 0.0)) or 0.0)
    if 0 < log_rate < a.fps / a.speedup:  # frames would repeat stored rows
        print(f"  note: the result stores {log_rate:g} rows per second, fewer than the "
              f"{a.fps / a.speedup:g} frames per simulated second: the motion will jerk "
              "(simulate with a higher --log-rate for smooth frames)")
    bar = progress_bar(n, "rendering", "frame", a.progress)
    try:
        animate(r, out, fps=a.fps, speedup=a.speedup, start_s=a.start, end_s=end,
                progress=None if bar is None else (lambda i, total: bar.update(1)))
    finally:
        if bar is not None:
            bar.close()
    print(f"wrote {out}")
    return 0
