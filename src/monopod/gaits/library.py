"""The shipped library of energy-optimal gaits of the `reference` robot (docs/gaits.md).

Files live in ``monopod/data/gaits/``: one gait file per family and speed (`gait.py` format)
and ``index.json`` listing them with their headline numbers. A *family* is one set of
optimizer options solved at every library speed; the families differ in the foot clearance
of the flight (`GaitOptions.clearance`), all keep the stance force inside the default
friction cone mu = 1.0:

* ``standard``: 0.04 l0 (1.16 cm), the smallest hop, for flat ground and slopes;
* ``clear4cm``: 0.14 l0 (4.06 cm, one sigma of the paper's rough terrain);
* ``clear8cm``: 0.28 l0 (8.12 cm, two sigma: the swing foot clears 98 % of the sample
  heights of sigma 4.06 cm ground above its mean).

Regenerate with

    monopod gait library --out DIR                 # a library of your own, in DIR
    monopod gait library --replace-package-data    # overwrite the installed package's copy

(`python -m monopod.gaits.library` takes the same options), which solves each family's
speeds in increasing order by continuation (each solve starts from the previous speed's gait,
the first one from the kinematic template), falls back to a cold start and then to
intermediate speeds if a solve fails, checks every gait independently (`validate`) and
writes the files atomically, all solved before the first file is written.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import asdict
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..params import RobotParams
from .gait import Gait, load_gait, save_gait
from .optimize import GaitOptimizationError, GaitOptions, optimize_gait
from .validate import collocation_residuals, integrate_stride

LIBRARY_SPEEDS_CM_S = (0.0, 3.2, 6.0, 9.0, 12.0, 14.5, 17.0, 20.0, 25.0)
# family -> foot clearance of the flight (l0); see the module docstring
FAMILIES: dict[str, float] = {"standard": 0.04, "clear4cm": 0.14, "clear8cm": 0.28}
DEFAULT_FAMILY = "standard"
INDEX = "index.json"
INDEX_FORMAT = "monopod-gait-library"
INDEX_VERSION = 2


def library_dir() -> Path:
    return Path(str(resources.files("monopod"))) / "data" / "gaits"


def family_options(family: str) -> GaitOptions:
    """The optimizer options of a library family (the defaults with its clearance)."""
    if family not in FAMILIES:
        raise ParameterError("family", family, f"must be one of {list(FAMILIES)}")
    return GaitOptions(clearance=FAMILIES[family])


def gait_filename(speed_cm_s: float, family: str = DEFAULT_FAMILY) -> str:
    tag = "" if family == DEFAULT_FAMILY else f"{family}_"
    return f"reference_{tag}v{speed_cm_s:05.1f}cm_s.npz"


def _read_index(directory: str | os.PathLike | None) -> dict[str, Any]:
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
    return index


def list_families(directory: str | os.PathLike | None = None) -> dict[str, dict[str, Any]]:
    """family -> {clearance, clearance_cm, options, description} of the library index."""
    return dict(_read_index(directory)["families"])


def list_library(directory: str | os.PathLike | None = None,
                 family: str | None = DEFAULT_FAMILY) -> list[dict[str, Any]]:
    """Entries of the library index (family, speed_cm_s, file, work_positive_J, cot, ...)
    of one family (None: every family)."""
    index = _read_index(directory)
    if family is not None and family not in index["families"]:
        raise ParameterError("family", family, f"must be one of {list(index['families'])}")
    return [e for e in index["gaits"] if family is None or e["family"] == family]


def load_library_gait(speed_cm_s: float, directory: str | os.PathLike | None = None,
                      *, family: str = DEFAULT_FAMILY, tol_cm_s: float = 0.05) -> Gait:
    """The library gait of `family` at `speed_cm_s` (one of `LIBRARY_SPEEDS_CM_S`), checked
    against the reference robot's physics hash."""
    entries = list_library(directory, family)
    for e in entries:
        if abs(e["speed_cm_s"] - float(speed_cm_s)) <= tol_cm_s:
            path = Path(directory) if directory is not None else library_dir()
            return load_gait(path / e["file"], RobotParams.reference())
    speeds = ", ".join(f"{e['speed_cm_s']:g}" for e in entries)
    raise ParameterError("speed_cm_s", speed_cm_s,
                         f"must be one of the library's ({family}): {speeds}")


def _write_json_atomic(path: Path, obj: Any) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(obj, f, indent=1, sort_keys=True)
            f.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    families: tuple[str, ...] | None = None,
    *,
    verbose: bool = True,
    replace_package_data: bool = False,
) -> dict[str, Any]:
    """Solve, validate and write the library (every family of `FAMILIES` unless `families`
    names some) into `out_dir`; returns the index it wrote.

    The installed package's copy (`library_dir()`) is overwritten only when asked for with
    `replace_package_data=True` (and no `out_dir`). Every gait is solved and validated before
    the first file is written, so a failed solve leaves the target folder as it was.
    """
    if (out_dir is None) == (not replace_package_data):
        raise ParameterError("out_dir", out_dir, "give a folder, or replace_package_data=True "
                             "(and no folder) to overwrite the installed library")
    params = RobotParams.reference()
    fams = tuple(FAMILIES) if families is None else tuple(families)
    for fam in fams:
        family_options(fam)  # validates the name
    out = Path(out_dir) if out_dir is not None else library_dir()
    sf = params.units.factor("speed_cm")
    cm = params.units.factor("length_cm")
    solved: list[tuple[str, Gait]] = []
    entries = []
    fam_index: dict[str, dict[str, Any]] = {}
    log: list[str] = []
    first_try = 0
    t_all = time.perf_counter()
    for fam in fams:
        opt = family_options(fam)
        fam_index[fam] = {
            "clearance": opt.clearance,
            "clearance_cm": opt.clearance * cm,
            "friction_mu": opt.friction_mu,
            "options": {k: v for k, v in asdict(opt).items()},
        }
        prev: Gait | None = None
        v_prev = 0.0
        for v_cm in sorted(speeds_cm_s):
            v = v_cm / sf
            n_log = len(log)
            t0 = time.perf_counter()
            gait = _solve_with_fallback(params, v, prev, v_prev, opt, log)
            wall = time.perf_counter() - t0
            first_try += len(log) == n_log
            res = collocation_residuals(gait)
            integ = integrate_stride(gait)
            fname = gait_filename(v_cm, fam)
            gait.info["family"] = fam
            gait.info["validation"] = {
                "max_collocation_residual": max(res["dynamics"], res["collocation"],
                                                res["impact"], res["periodicity"]),
                "stance_foot_drift": res["stance_foot_drift"],
                "integration_end_error": integ.end_error,
                "integration_max_state_error": integ.max_state_error,
            }
            solved.append((fname, gait))
            imp = gait.info["impulse"]
            entry = {
                "family": fam,
                "clearance_cm": opt.clearance * cm,
                "speed_cm_s": v_cm,
                "speed": v,
                "file": fname,
                "period_s": gait.period * params.units.factor("time"),
                "flight_s": gait.durations["flight"] * params.units.factor("time"),
                "stance_s": gait.durations["stance"] * params.units.factor("time"),
                "work_positive_J": gait.work_positive_J,
                "cot": gait.cot if v > 0 else None,
                "friction_ratio_max": gait.cost["friction_ratio_max"],
                "impulse_friction_ratio": abs(imp[0]) / imp[1] if imp[1] > 0 else 0.0,
                "iterations": gait.info["iterations"],
                "solve_wall_s": wall,
                "first_attempt": len(log) == n_log,
                **gait.info["validation"],
            }
            entries.append(entry)
            if verbose:
                cot = f"{gait.cot:.4f}" if v > 0 else "  -   "
                print(f"{fam:>9} {v_cm:5.1f} cm/s  W+ {gait.work_positive_J:.4f} J  COT {cot}"
                      f"  T {entry['period_s']:.4f} s  |lt|/ln {entry['friction_ratio_max']:.3f}"
                      f"  it {entry['iterations']:4d}  {wall:5.2f} s  "
                      f"res {entry['max_collocation_residual']:.1e}  "
                      f"replay err {integ.end_error:.1e}", flush=True)
            prev, v_prev = gait, v
    index = {
        "format": INDEX_FORMAT,
        "format_version": INDEX_VERSION,
        "params": "reference",
        "physics_hash": params.physics_hash(),
        "families": fam_index,
        "convergence": {"solves": len(entries), "first_attempt": first_try,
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
    print(f"converged at first attempt: {c['first_attempt']}/{c['solves']} solves; "
          f"total {idx['build_time_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
