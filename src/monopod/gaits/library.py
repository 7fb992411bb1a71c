"""The shipped library of energy-optimal gaits of the `reference` robot (SPEC 4).

Files live in ``monopod/data/gaits/``: one gait file per speed (`gait.py` format) and
``index.json`` listing them with their headline numbers. Regenerate with

    monopod gait library --out DIR                 # a library of your own, in DIR
    monopod gait library --replace-package-data    # overwrite the installed package's copy

(`python -m monopod.gaits.library` takes the same options)
which solves the speeds in increasing order by continuation (each solve starts from the
previous speed's gait, the first one from the kinematic template), falls back to a cold
start and then to intermediate speeds if a solve fails, checks every gait independently
(`validate`) and writes the files atomically.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..io import atomic_write
from ..params import RobotParams
from .gait import Gait, load_gait, save_gait
from .optimize import GaitOptimizationError, GaitOptions, optimize_gait
from .validate import collocation_residuals, integrate_stride

LIBRARY_SPEEDS_CM_S = (0.0, 3.2, 6.0, 9.0, 12.0, 14.5, 17.0, 20.0, 25.0)
INDEX = "index.json"
INDEX_FORMAT = "monopod-gait-library"
INDEX_VERSION = 1


def library_dir() -> Path:
    return Path(str(resources.files("monopod"))) / "data" / "gaits"


def gait_filename(speed_cm_s: float) -> str:
    return f"reference_v{speed_cm_s:05.1f}cm_s.npz"


def list_library(directory: str | os.PathLike | None = None) -> list[dict[str, Any]]:
    """Entries of the library index (speed_cm_s, file, work_positive_J, cot, ...)."""
    path = Path(directory) if directory is not None else library_dir()
    try:
        index = json.loads((path / INDEX).read_text())
    except FileNotFoundError:
        raise ParameterError("gait library", str(path / INDEX),
                             "must exist (write one with `monopod gait library --out DIR`)"
                             ) from None
    if index.get("format") != INDEX_FORMAT or index.get("format_version") != INDEX_VERSION:
        raise ParameterError("format_version", index.get("format_version"),
                             f"must be {INDEX_VERSION} with format {INDEX_FORMAT!r}")
    return list(index["gaits"])


def load_library_gait(speed_cm_s: float, directory: str | os.PathLike | None = None,
                      *, tol_cm_s: float = 0.05) -> Gait:
    """The library gait at `speed_cm_s` (one of `LIBRARY_SPEEDS_CM_S`), checked against the
    reference robot's physics hash."""
    entries = list_library(directory)
    for e in entries:
        if abs(e["speed_cm_s"] - float(speed_cm_s)) <= tol_cm_s:
            path = Path(directory) if directory is not None else library_dir()
            return load_gait(path / e["file"], RobotParams.reference())
    speeds = ", ".join(f"{e['speed_cm_s']:g}" for e in entries)
    raise ParameterError("speed_cm_s", speed_cm_s, f"must be one of the library's: {speeds}")


def _write_json_atomic(path: Path, obj: Any) -> None:
    text = json.dumps(obj, indent=1, sort_keys=True) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def _solve_with_fallback(params: RobotParams, v: float, prev: Gait | None, v_prev: float,
                         opt: GaitOptions, log: list[str], depth: int = 0) -> Gait:
    """Continuation step to speed v; on failure try a cold start, then split the step."""
    try:
        return optimize_gait(params, v, options=opt, initial=prev)
    except GaitOptimizationError as exc:
        log.append(f"v={v:.5f}: warm start failed ({exc})")
    try:
        return optimize_gait(params, v, options=opt)
    except GaitOptimizationError as exc:
        log.append(f"v={v:.5f}: cold start failed ({exc})")
    if prev is None or depth >= 4:
        raise GaitOptimizationError(f"no gait found at speed {v:g}")
    mid = 0.5 * (v + v_prev)
    g_mid = _solve_with_fallback(params, mid, prev, v_prev, opt, log, depth + 1)
    return _solve_with_fallback(params, v, g_mid, mid, opt, log, depth + 1)


def build_library(
    out_dir: str | os.PathLike | None = None,
    speeds_cm_s: tuple[float, ...] = LIBRARY_SPEEDS_CM_S,
    options: GaitOptions | None = None,
    *,
    verbose: bool = True,
    replace_package_data: bool = False,
) -> dict[str, Any]:
    """Solve, validate and write the library into `out_dir`; returns the index it wrote.

    The installed package's copy (`library_dir()`) is overwritten only when asked for with
    `replace_package_data=True` (and no `out_dir`). Every gait is solved and validated before
    the first file is written, so a failed solve leaves the target folder as it was.
    """
    if (out_dir is None) == (not replace_package_data):
        raise ParameterError("out_dir", out_dir, "give a folder, or replace_package_data=True "
                             "(and no folder) to overwrite the installed library")
    params = RobotParams.reference()
    opt = options if options is not None else GaitOptions()
    out = Path(out_dir) if out_dir is not None else library_dir()
    solved: list[tuple[str, Gait]] = []
    sf = params.units.factor("speed_cm")
    entries = []
    log: list[str] = []
    first_try = 0
    prev: Gait | None = None
    v_prev = 0.0
    t_all = time.perf_counter()
    for v_cm in sorted(speeds_cm_s):
        v = v_cm / sf
        n_log = len(log)
        t0 = time.perf_counter()
        gait = _solve_with_fallback(params, v, prev, v_prev, opt, log)
        wall = time.perf_counter() - t0
        first_try += len(log) == n_log
        res = collocation_residuals(gait)
        integ = integrate_stride(gait)
        fname = gait_filename(v_cm)
        gait.info["validation"] = {
            "max_collocation_residual": max(res["dynamics"], res["collocation"],
                                            res["impact"], res["periodicity"]),
            "stance_foot_drift": res["stance_foot_drift"],
            "integration_end_error": integ.end_error,
            "integration_max_state_error": integ.max_state_error,
        }
        solved.append((fname, gait))
        entry = {
            "speed_cm_s": v_cm,
            "speed": v,
            "file": fname,
            "period_s": gait.period * params.units.factor("time"),
            "flight_s": gait.durations["flight"] * params.units.factor("time"),
            "stance_s": gait.durations["stance"] * params.units.factor("time"),
            "work_positive_J": gait.work_positive_J,
            "cot": gait.cot if v > 0 else None,
            "iterations": gait.info["iterations"],
            "solve_wall_s": wall,
            "first_attempt": len(log) == n_log,
            **gait.info["validation"],
        }
        entries.append(entry)
        if verbose:
            cot = f"{gait.cot:.4f}" if v > 0 else "  -   "
            print(f"{v_cm:5.1f} cm/s  W+ {gait.work_positive_J:.4f} J  COT {cot}  "
                  f"T {entry['period_s']:.4f} s  it {entry['iterations']:4d}  "
                  f"{wall:5.2f} s  res {entry['max_collocation_residual']:.1e}  "
                  f"replay err {integ.end_error:.1e}", flush=True)
        prev, v_prev = gait, v
    index = {
        "format": INDEX_FORMAT,
        "format_version": INDEX_VERSION,
        "params": "reference",
        "physics_hash": params.physics_hash(),
        "options": {k: v for k, v in asdict(opt).items()},
        "convergence": {"speeds": len(entries), "first_attempt": first_try,
                        "fallback_log": log},
        "build_time_s": time.perf_counter() - t_all,
        "generator": "monopod gait library",
        "gaits": entries,
    }
    out.mkdir(parents=True, exist_ok=True)
    for fname, gait in solved:
        save_gait(gait, out / fname)
    _write_json_atomic(out / INDEX, index)  # last: the index only lists files that exist
    return index


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate the shipped gait library.")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--out", default=None, help="output folder")
    g.add_argument("--replace-package-data", action="store_true",
                   help="overwrite the installed package's library")
    args = ap.parse_args(argv)
    idx = build_library(args.out, replace_package_data=args.replace_package_data)
    c = idx["convergence"]
    print(f"converged at first attempt: {c['first_attempt']}/{c['speeds']} speeds; "
          f"total {idx['build_time_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
