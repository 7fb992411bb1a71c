"""A small study directory made of real short simulations, in the format `monopod reproduce`
writes (docs/file-formats.md, "Study directory"): for the report's tests, its documentation
and the Fig. 3 of docs/cli.md, while the full `reproduce` runs elsewhere.

Every number in it comes from a run made here (Table I's scenarios at mu = 1 and 3 for a few
seconds, scenario 5 over a few slopes and desired speeds, a bisection of scenario 5's uphill
slope); only the paper's column is quoted from the paper. The study is marked ``quick``: its
runs last seconds, not the paper's 150 s, and its cells say so.

    python -m monopod.reporting.study_fixture OUT_DIR [--seconds 8]
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import check_range
from ..io import atomic_write
from .study import LABELS, PAPER_TABLE1

MUS = (1.0, 3.0)


def run_id(params: dict[str, Any]) -> str:
    """A stable hash of a run's parameters (the same run always gets the same id)."""
    text = json.dumps(params, sort_keys=True, default=float)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _nan(v) -> float:
    return math.nan if v is None else float(v)


def run_row(run, params: dict[str, Any], worker: str = "fixture") -> dict[str, Any]:
    """One row of runs.parquet (the contract's columns) for a finished ScenarioRun."""
    s = run.summary
    return {"run_id": run_id(params), **params,
            "status": "fell" if s["fell"] else "ok",
            "failure_reason": s["failure"] or "", "error": "",
            "end_time_s": float(s["duration_s"]), "strides": int(s["strides"]),
            "steady_speed_cm_s": _nan(s["steady_speed_cm_s"]),
            "speed_std_cm_s": _nan(s["speed_std_cm_s"]),
            "energy_per_stride_J": _nan(s["energy_per_stride_J"]),
            "steady_energy_per_stride_J": _nan(s.get("steady_energy_per_stride_J")),
            "cot": _nan(s["cot"]), "max_friction_ratio": float(s["max_friction_ratio"]),
            "wall_s": float(s["wall_s"]), "worker": worker}


def q_si(result, q: np.ndarray) -> np.ndarray:
    """q (n, 5) normalized -> SI: x, y, l in cm, phi, alpha in deg."""
    u = result.params.units
    cm, deg = u.factor("length_cm"), u.factor("angle_deg")
    return q * np.array([cm, cm, deg, deg, cm])


def _outcome(s: dict) -> str:
    return (f"fell at {s['failure_time_s']:.2f} s ({s['failure']})" if s["fell"]
            else f"no fall in {s['duration_s']:.3g} s")


def make_study(path: str | Path, *, seconds: float = 8.0, fig5_seconds: float = 6.0,
               slopes_deg=(-5.0, 0.0, 5.0), speeds_cm_s=(9.0, 14.5, 20.0),
               animation: bool = True, robustness: bool = True, log=None) -> Path:
    """Write a quick study directory at `path` (created) from real short runs:
    study.json, runs.parquet, table1.json, fig3.npz, fig4.npz, fig5.parquet,
    robustness.json (a bisection of scenario 5's uphill slope) and animation/ (scenario 5).
    `seconds`: each Table I run; `fig5_seconds`: each regulator run. Returns the path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .. import __version__
    from ..scenarios import run_scenario
    from ..terrain_spec import make_terrain

    check_range("seconds", seconds, 1.0, 150.0, unit="s")
    check_range("fig5_seconds", fig5_seconds, 1.0, 150.0, unit="s")
    say = log or (lambda msg: None)
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    table_runs: dict[tuple[int, float], Any] = {}
    for mu in MUS:
        for n in (1, 2, 3, 4, 5):
            run = run_scenario(n, duration_s=seconds, friction=mu)
            table_runs[n, mu] = run
            rows.append(run_row(run, {"scenario": n, "speed_cm_s": run.summary[
                "desired_speed_cm_s"], "slope_deg": 0.0, "sigma_cm": 0.0, "seed": 0,
                "friction_mu": mu, "duration_s": seconds}))
            say(f"scenario {n}, mu = {mu:g}: {_outcome(run.summary)}")
    # Fig. 5: the regulator over slopes and desired speeds
    f5: dict[str, list] = {c: [] for c in ("slope_deg", "desired_speed_cm_s",
                                           "steady_speed_cm_s", "speed_std_cm_s", "fell",
                                           "friction_mu")}
    for mu in MUS:
        for sl in slopes_deg:
            for v in speeds_cm_s:
                ter = make_terrain("slope", slope_deg=sl) if sl else make_terrain("flat")
                run = run_scenario(5, terrain=ter, duration_s=fig5_seconds, speed_cm_s=v,
                                   friction=mu)
                s = run.summary
                rows.append(run_row(run, {"scenario": 5, "speed_cm_s": v, "slope_deg": sl,
                                          "sigma_cm": 0.0, "seed": 0, "friction_mu": mu,
                                          "duration_s": fig5_seconds}))
                for c, val in (("slope_deg", sl), ("desired_speed_cm_s", v),
                               ("steady_speed_cm_s", _nan(s["steady_speed_cm_s"])),
                               ("speed_std_cm_s", _nan(s["speed_std_cm_s"])),
                               ("fell", bool(s["fell"])), ("friction_mu", mu)):
                    f5[c].append(val)
        say(f"Fig. 5 runs at mu = {mu:g}: {sum(not f for f in f5['fell'])} of "
            f"{len(f5['fell'])} without a fall so far")
    robust: list[dict[str, Any]] = []
    if robustness:
        lo, hi, rs = 0.0, 40.0, min(seconds, 4.0)
        for _ in range(4):
            mid = 0.5 * (lo + hi)
            run = run_scenario(5, terrain=make_terrain("slope", slope_deg=mid), duration_s=rs)
            rows.append(run_row(run, {"scenario": 5, "speed_cm_s": 14.5, "slope_deg": mid,
                                      "sigma_cm": 0.0, "seed": 0, "friction_mu": 1.0,
                                      "duration_s": rs}))
            lo, hi = (mid, hi) if not run.summary["fell"] else (lo, mid)
        robust.append({"knob": "slope_deg", "unit": "deg", "threshold": lo,
                       "rule": f"largest uphill slope scenario 5 survives (no fall in "
                               f"{rs:g} s, mu = 1), by 4 bisection steps in [0, 40] deg: "
                               f"a fall somewhere in ({lo:g}, {hi:g}] deg"})
    write_table1(out, table_runs, f5, seconds, fig5_seconds)
    write_fig3(out, {n: table_runs[n, 1.0] for n in (1, 2, 3)})
    write_fig4(out, table_runs[5, 1.0])
    tab5 = pa.table({"slope_deg": pa.array(f5["slope_deg"], pa.float64()),
                     "desired_speed_cm_s": pa.array(f5["desired_speed_cm_s"], pa.float64()),
                     "steady_speed_cm_s": pa.array(f5["steady_speed_cm_s"], pa.float64()),
                     "speed_std_cm_s": pa.array(f5["speed_std_cm_s"], pa.float64()),
                     "fell": pa.array(f5["fell"], pa.bool_()),
                     "friction_mu": pa.array(f5["friction_mu"], pa.float64())})
    atomic_write(out / "fig5.parquet", lambda tmp: pq.write_table(tab5, tmp))
    write_runs(out / "runs.parquet", rows)
    if robust:
        text = json.dumps(robust, indent=2) + "\n"
        atomic_write(out / "robustness.json", lambda tmp: Path(tmp).write_text(text))
    if animation:
        anim = table_runs[5, 1.0]
        (out / "animation").mkdir(exist_ok=True)
        anim.result.save(out / "animation" / "result.npz")
        text = json.dumps(anim.summary, indent=2, default=float) + "\n"
        atomic_write(out / "animation" / "summary.json", lambda tmp: Path(tmp).write_text(text))
    n_failed = sum(r["status"] != "ok" for r in rows)
    info = {"format": "monopod-study", "version": 1, "kind": "reproduce",
            "title": "Table I and Figs. 3-5, quick fixture (short real runs)",
            "command": " ".join(["python -m monopod.reporting.study_fixture", str(path),
                                 "--seconds", f"{seconds:g}"]),
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "wall_s": time.perf_counter() - t_start, "quick": True,
            "package_version": __version__,
            "rules": {"survival": f"no fall in the run's {seconds:g} s (Table I runs) or "
                                  f"{fig5_seconds:g} s (Fig. 5 runs); not the paper's 150 s",
                      "seeds": "flat ground and slopes only (no rough-terrain seeds)",
                      "mu": "every Table I cell at mu = 1.0 and mu = 3.0",
                      "steady state": "the second half of each run"},
            "grid": {"scenario": [1, 2, 3, 4, 5], "friction_mu": list(MUS),
                     "slope_deg": list(slopes_deg), "speed_cm_s": list(speeds_cm_s)},
            "n_runs": len(rows), "n_failed_runs": n_failed}
    text = json.dumps(info, indent=2) + "\n"
    atomic_write(out / "study.json", lambda tmp: Path(tmp).write_text(text))
    say(f"wrote the study {out} ({len(rows)} runs in {info['wall_s']:.1f} s)")
    return out


def write_runs(path: Path, rows: list[dict[str, Any]]) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tab = pa.Table.from_pylist(rows)
    return atomic_write(path, lambda tmp: pq.write_table(tab, tmp))


def write_table1(out: Path, runs: dict, f5: dict, seconds: float, fig5_seconds: float) -> None:
    tab: dict[str, Any] = {"scenarios": [1, 2, 3, 4, 5], "rows": []}

    def row(key, mu, cells):
        tab["rows"].append({"key": key, "label": LABELS[key], "mu": mu, "cells": cells,
                            "paper": PAPER_TABLE1[key]})

    for mu in MUS:
        cells = {}
        for n in (1, 2, 3, 4, 5):
            s = runs[n, mu].summary
            cells[str(n)] = {"value": not s["fell"], "text": _outcome(s)}
        row("stability", mu, cells)
        row("rough_sigma_cm", mu, {str(n): {"value": None, "text": "not run (quick)"}
                                   for n in (4, 5)})
        sel = [i for i, (m, v) in enumerate(zip(f5["friction_mu"], f5["desired_speed_cm_s"],
                                                strict=True)) if m == mu and v == 14.5]
        kept = [f5["slope_deg"][i] for i in sel if not f5["fell"][i]]
        tested = ", ".join(f"{f5['slope_deg'][i]:g}" for i in sel)
        cell5 = ({"value": [min(kept), max(kept)],
                  "text": f"{min(kept):g} to {max(kept):g} deg of {tested} tested "
                          f"({fig5_seconds:g} s)"} if kept
                 else {"value": None, "text": f"none of {tested} deg survived"})
        row("slope_range_deg", mu, {"5": cell5})
        cells = {}
        for n in (4, 5):
            s = runs[n, mu].summary
            v = s["steady_speed_cm_s"]
            cells[str(n)] = {"value": v, "text": f"{v:.2f} cm/s (desired "
                             f"{s['desired_speed_cm_s']:.1f})" if v == v else "-"}
        row("speed_reached", mu, cells)
        ok = [i for i, m in enumerate(f5["friction_mu"]) if m == mu and not f5["fell"][i]]
        err = [abs(f5["steady_speed_cm_s"][i] - f5["desired_speed_cm_s"][i]) for i in ok]
        n_mu = sum(m == mu for m in f5["friction_mu"])
        row("speed_tracking", mu, {"5": {
            "value": bool(err) and max(err) < 1.0,
            "text": (f"{len(ok)} of {n_mu} (slope, speed) points stable; worst error "
                     f"{max(err):.2f} cm/s" if err else f"0 of {n_mu} points stable")}})
        cells = {}
        for n in (4, 5):
            s = runs[n, mu].summary
            e = s.get("steady_energy_per_stride_J")
            g = s["gait_energy_per_stride_J"]
            cells[str(n)] = ({"value": e, "text": f"{e:.3f} J (optimal gait {g:.3f} J, "
                              f"{100 * (e / g - 1):+.0f} %)"} if e is not None
                             else {"value": None, "text": "no stride in the second half"})
        row("energy_per_stride_J", mu, cells)
    text = json.dumps(tab, indent=2) + "\n"
    atomic_write(out / "table1.json", lambda tmp: Path(tmp).write_text(text))


def write_fig3(out: Path, runs: dict) -> None:
    arrays: dict[str, np.ndarray] = {}
    for n, run in runs.items():
        r = run.result
        arrays[f"s{n}_t"] = r.t * r.params.units.time_s
        arrays[f"s{n}_q"] = q_si(r, r.q)
        arrays[f"s{n}_q_des"] = q_si(r, run.decisions()["q_des"])
        arrays[f"s{n}_end_s"] = np.float64(r.end_time * r.params.units.time_s)
        arrays[f"s{n}_failure"] = np.array(r.failure_reason if r.failed else "")
    atomic_write(out / "fig3.npz", lambda tmp: np.savez_compressed(tmp, **arrays))


def write_fig4(out: Path, run, window_s: float = 3.0) -> None:
    """Scenario 5's steady state: the last `window_s` of the run (at most its second half)
    and the strides of the second half."""
    r = run.result
    u = r.params.units
    t = r.t * u.time_s
    t_end = r.end_time * u.time_s
    sel = t >= t_end - min(window_s, 0.5 * t_end)
    st = r.strides()
    half = st["t_start"] >= 0.5 * r.end_time
    s = run.summary
    arrays = {"t": t[sel], "q": q_si(r, r.q[sel]),
              "q_des": q_si(r, run.decisions()["q_des"][sel]),
              "stride_t_start": st["t_start"][half] * u.time_s,
              "stride_energy_J": st["positive_work"][half] * u.energy_J,
              "stride_cot": st["cot"][half],
              "gait_energy_J": np.float64(run.gait.work_positive_J),
              "gait_cot": np.float64(run.gait.cot),
              "speed_cm_s": np.float64(_nan(s["steady_speed_cm_s"])),
              "desired_speed_cm_s": np.float64(s["desired_speed_cm_s"])}
    atomic_write(out / "fig4.npz", lambda tmp: np.savez_compressed(tmp, **arrays))


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m monopod.reporting.study_fixture",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("out", help="study directory to write")
    ap.add_argument("--seconds", type=float, default=8.0, help="each Table I run [s]")
    a = ap.parse_args(argv)
    make_study(a.out, seconds=a.seconds, log=lambda m: print(m, file=sys.stderr))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
