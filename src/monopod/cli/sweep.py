"""`monopod sweep`: run a grid of scenario runs in parallel (dask.distributed) into one table.

The grid is the product of repeated ``--param NAME=V1,V2,...`` (integers also as a range
``a..b``) and/or a TOML or JSON grid file (``--grid``: {name: [values]}). Every name and
value, and every combination, is checked before the cluster starts; a folder that holds an
unfinished sweep of the same grid is resumed, one of another grid is an error. Writes
OUT/runs.parquet (one row per run), OUT/study.json and, with --keep-logs, OUT/logs/<run_id>/.
"""

from __future__ import annotations

import argparse
import re
import socket
import sys

from ..errors import ParameterError
from . import options
from ._args import int_type

SCHEDULER_TIMEOUT_S = 3.0  # connect timeout of the --scheduler check [s]


def _print_params(file=None) -> None:
    from ..experiments.space import FIELDS

    file = file or sys.stdout
    print("sweep parameters (SI; default in brackets):", file=file)
    for f in FIELDS.values():
        d = "off" if f.default is None else f.default
        rng = f.allowed().replace("must be ", "")
        print(f"  {f.name:<18} [{d}] {f.help}; {rng}", file=file)
    print("  cfg.FIELD          a PaperConfig field of the controller (normalized), "
          "scenarios 2-5", file=file)
    print("  robot.FIELD        a RobotParams field of the simulated robot (normalized, "
          "as --set)", file=file)


def check_scheduler(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> None:
    """--scheduler: a dask address ([tcp://]HOST:PORT) where something answers within
    `timeout_s`, else one UsageError naming the option (checked before anything is written)."""
    from ._args import UsageError

    m = re.fullmatch(r"(?:tcp://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(\d{1,5})/?", address)
    if not m or not 1 <= int(m.group(2)) <= 65535:
        raise UsageError(f"--scheduler {address!r} is not a dask scheduler address: expected "
                         "tcp://HOST:PORT with a port in [1, 65535], e.g. tcp://127.0.0.1:8786")
    host, port = m.group(1).strip("[]"), int(m.group(2))
    why = None
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as e:
        why = "no answer" if isinstance(e, TimeoutError) else (e.strerror or str(e))
    if why is None:  # something listens: is it a dask scheduler? (its handshake)
        why = _dask_handshake(f"tcp://{m.group(1)}:{port}", timeout_s)
    if why is not None:
        raise UsageError(f"--scheduler {address}: no dask scheduler reachable there within "
                         f"{timeout_s:g} s ({why}); start one (`dask scheduler`) or leave "
                         "--scheduler out for a local cluster")


def _dask_handshake(address: str, timeout_s: float) -> str | None:
    """None if a dask scheduler answers at `address`, else why not (one phrase)."""
    import logging

    from distributed import Client

    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        Client(address, timeout=f"{timeout_s:g}s").close()
    except Exception as e:  # anything but a scheduler answers in many ways  # noqa: BLE001
        return f"what answers is not a dask scheduler: {type(e).__name__}"
    finally:
        quiet.setLevel(level)
    return None


def cmd_sweep(a) -> int:
    from ..experiments.space import load_grid_file, parse_param_args

    if a.list_params:
        from ._args import reject_unused

        reject_unused(a, [("param", "--param"), ("grid", "--grid"), ("workers", "--workers"),
                          ("scheduler", "--scheduler"), ("title", "--title")]
                      + [(d, f) for d, f in (("duration", "--duration"), ("out", "--out"),
                                             ("keep_logs", "--keep-logs"))
                         if options.typed(a, d)],
                      "with --list-params (it lists the parameters and exits)")
        _print_params()
        return 0
    grid = parse_param_args(a.param or [])
    if a.grid:
        for k, v in load_grid_file(a.grid).items():
            if k in grid:
                raise ParameterError("--param", k, f"is also in the grid file {a.grid}")
            grid[k] = v
    if not grid:
        raise ParameterError("--param", None, "give at least one --param NAME=V1,V2,... or "
                             "a --grid file (`monopod sweep --list-params` lists the names)")
    if a.scheduler and a.workers is not None:
        from ._args import UsageError

        raise UsageError("--workers has no effect with --scheduler (the cluster has its own "
                         "workers); leave it out")
    if a.scheduler:
        check_scheduler(a.scheduler)
    fixed = {}
    if options.typed(a, "duration"):
        if "duration_s" in grid:
            raise ParameterError("--duration", a.duration, "duration_s is also in the grid")
        fixed["duration_s"] = a.duration
    from ..experiments.runner import preflight
    from ..experiments.space import check_terrain_options_apply, expand
    from ..experiments.sweep import check_sweep_dir, run_sweep

    points = expand(grid, fixed)
    check_terrain_options_apply(grid, fixed, points)
    check_sweep_dir(a.out)
    preflight(points)
    command = a.command_line
    study = run_sweep(grid, a.out, fixed=fixed, workers=a.workers, scheduler=a.scheduler,
                      keep_logs=a.keep_logs, progress=a.progress, command=command,
                      title=a.title)
    return 0 if study["n_runs"] else 1


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `monopod sweep`."""
    sp = subparsers.add_parser(
        "sweep", help="run a grid of scenario runs in parallel into one Parquet table",
        description="Run every point of a grid of parameters (scenario, speed, slope, "
        "roughness, seed, join, friction, controller and robot overrides, sensor noise, delay, "
        "model mismatch, saturation) in parallel with dask.distributed; one row of summaries "
        "per run in OUT/runs.parquet, OUT/study.json. An interrupted sweep resumes when "
        "run again with the same grid and --out. All in SI units.")
    sp.add_argument("--param", action="append", metavar="NAME=V1,V2,...",
                    help="a swept parameter and its values (repeat; integers also a..b); "
                    "`--list-params` lists the names and ranges; default: none, give it or "
                    "--grid)")
    sp.add_argument("--grid", metavar="FILE", help="a TOML or JSON grid file "
                    "{name: [values]} (TOML: top level or a [grid] table) (default: none)")
    sp.add_argument("--out", default="runs/sweep", action=options.Typed,
                    help="study folder (default runs/sweep)")
    options.track(sp, "out")
    options.add(sp, "duration", help="simulated time of every run (the paper's: 150)",
                metavar="S")
    sp.add_argument("--workers", type=int_type("--workers", 1, 1024), default=None,
                    help="local worker processes (default: one per core)")
    sp.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="an existing dask scheduler (e.g. tcp://host:8786) instead of a "
                    "local cluster (default: a local cluster)")
    sp.add_argument("--keep-logs", action="store_true",
                    help="also write every run's full log to OUT/logs/<run_id>/ "
                    "(result.npz at the control rate: ~0.24 MB per simulated second) "
                    "(default off)")
    sp.add_argument("--title", default=None, help="title of the study (study.json) "
                    "(default: parameter sweep)")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on in a terminal)")
    sp.add_argument("--list-params", action="store_true",
                    help="list the sweep parameters with their ranges and exit (default off)")
    sp.set_defaults(func=cmd_sweep)
    return sp
