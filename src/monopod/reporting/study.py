"""Reading a study directory (the files `monopod reproduce` and `monopod sweep` write) for
`monopod report`. The format is documented in docs/file-formats.md ("Study directory").

`load_study(path)` checks study.json first (format "monopod-study", version 1, kind
"reproduce" or "sweep") and then every other file that exists, each against its part of the
format; what is wrong is one `ParameterError` naming the file and the field, before any
drawing starts. Files that are absent are absent: the report renders what there is.
Everything here is SI, as the study's files are.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..io import describe_file

FORMAT = "monopod-study"
VERSION = 1
KINDS = ("reproduce", "sweep")
STATUSES = ("ok", "fell", "error")
TABLE1_KEYS = ("stability", "rough_sigma_cm", "slope_range_deg", "speed_reached",
               "speed_tracking", "energy_per_stride_J")
FIG3_SCENARIOS = (1, 2, 3)
FIG4_ARRAYS = ("t", "q", "q_des", "stride_t_start", "stride_energy_J", "stride_cot",
               "gait_energy_J", "gait_cot", "speed_cm_s", "desired_speed_cm_s")
FIG5_COLUMNS = ("slope_deg", "desired_speed_cm_s", "steady_speed_cm_s", "speed_std_cm_s",
                "fell", "friction_mu")
RUNS_REQUIRED = ("run_id", "status")
# the paper's Table I (Faraji et al., ICRA 2013) and its text (4.21 J vs 3.16 J), as printed:
# the `paper` cells of table1.json (`monopod reproduce` and the fixture write these)
PAPER_TABLE1: dict[str, dict[str, str]] = {
    "stability": {"1": "no", "2": "no", "3": "no", "4": "yes", "5": "yes"},
    "rough_sigma_cm": {"1": "-", "2": "-", "3": "-", "4": "4.06 cm", "5": "2.32 cm"},
    "slope_range_deg": {"1": "-", "2": "-", "3": "-", "4": "-45 to 20 deg",
                        "5": "-35 to 15 deg"},
    "speed_reached": {"4": "about 3.2 cm/s", "5": "about 14.5 cm/s"},
    "speed_tracking": {"1": "no", "2": "no", "3": "no", "4": "no", "5": "yes"},
    "energy_per_stride_J": {"5": "4.21 J (optimal gait 3.16 J)"},
}
# the `label` of each table1.json key (SI words)
LABELS = {
    "stability": "stability (no fall over the run)",
    "rough_sigma_cm": "rough terrain, largest sigma survived [cm]",
    "slope_range_deg": "slope range survived [deg]",
    "speed_reached": "speed reached, second half [cm/s]",
    "speed_tracking": "following a desired speed",
    "energy_per_stride_J": "energy per stride, second half [J]",
}
# the coordinates of q in fig3.npz / fig4.npz, with their SI units
Q_NAMES = (("x", "cm"), ("y", "cm"), ("phi", "deg"), ("alpha", "deg"), ("l", "cm"))


def _err(where: str, value: object, allowed: str) -> ParameterError:
    return ParameterError(where, value, allowed)


def _is_num(v: object) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


@dataclass
class Study:
    """A study directory, read and checked. Absent optional files are None."""

    path: Path
    info: dict[str, Any]
    runs: Any | None = None  # pyarrow.Table
    table1: dict[str, Any] | None = None
    fig3: dict[int, dict[str, Any]] | None = None
    fig4: dict[str, Any] | None = None
    fig5: dict[str, np.ndarray] | None = None
    robustness: list[dict[str, Any]] | None = None
    rough_grid: list[dict[str, Any]] | None = None
    animation: Any | None = None  # SimulationResult
    animation_summary: dict[str, Any] | None = None
    missing: list[str] = field(default_factory=list)

    @property
    def quick(self) -> bool:
        return bool(self.info.get("quick", False))

    @property
    def kind(self) -> str:
        return str(self.info["kind"])


def _read_json(p: Path, name: str):
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise _err(name, str(p), f"is not UTF-8 JSON text (it is {describe_file(p)})") from None
    except json.JSONDecodeError as exc:
        raise _err(name, str(p), f"is not valid JSON ({exc.msg} at line {exc.lineno}, "
                   f"column {exc.colno}); it is {describe_file(p)}") from None


def read_study_info(study_dir: str | Path) -> dict[str, Any]:
    """study.json of a study directory, checked: format, version, kind and the types of the
    fields the report reads. One ParameterError naming the field otherwise."""
    d = Path(study_dir)
    if not d.exists():
        raise _err("STUDY", str(d), "does not exist; give a study directory (the folder "
                   "`monopod reproduce` or `monopod sweep` wrote)")
    if not d.is_dir():
        raise _err("STUDY", str(d), f"is not a folder (it is {describe_file(d)}); give a study "
                   "directory holding study.json")
    p = d / "study.json"
    if not p.is_file():
        raise _err("STUDY", str(d), "has no study.json, so it is not a study directory "
                   "(written by `monopod reproduce` / `monopod sweep`; docs/file-formats.md)")
    info = _read_json(p, "study.json")
    if not isinstance(info, dict):
        raise _err("study.json", type(info).__name__, "must be a JSON object")
    fmt = info.get("format")
    if fmt != FORMAT:
        raise _err("study.json: format", fmt, f'must be "{FORMAT}"')
    ver = info.get("version")
    if ver != VERSION or isinstance(ver, bool):
        raise _err("study.json: version", ver, f"must be {VERSION} (this monopod reads "
                   f"version {VERSION} only)")
    if info.get("kind") not in KINDS:
        raise _err("study.json: kind", info.get("kind"), f"must be one of {list(KINDS)}")
    for key, typ, what in (("title", str, "a string"), ("command", str, "a string"),
                           ("created_utc", str, "an ISO time string"),
                           ("package_version", str, "a string"), ("quick", bool, "true or false"),
                           ("rules", dict, "an object {name: text}"),
                           ("grid", dict, "an object {parameter: [values]}")):
        if key in info and info[key] is not None and not isinstance(info[key], typ):
            raise _err(f"study.json: {key}", info[key], f"must be {what}")
    for key in ("wall_s",):
        if key in info and info[key] is not None and not (_is_num(info[key])
                                                          and info[key] >= 0):
            raise _err(f"study.json: {key}", info[key], "must be a number >= 0 [s]")
    for key in ("n_runs", "n_failed_runs"):
        v = info.get(key)
        if v is not None and not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
            raise _err(f"study.json: {key}", v, "must be an integer >= 0")
    for k, v in (info.get("rules") or {}).items():
        if not isinstance(v, str):
            raise _err(f"study.json: rules.{k}", v, "must be a text")
    for k, v in (info.get("grid") or {}).items():
        if not isinstance(v, list):
            raise _err(f"study.json: grid.{k}", v, "must be a list of values")
    return info


def _read_parquet(p: Path, name: str):
    import pyarrow.parquet as pq

    try:
        return pq.read_table(p)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds
        raise _err(name, str(p), f"is not a readable Parquet table (it is {describe_file(p)}: "
                   f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
                   ) from None


def _check_runs(tab) -> None:
    cols = tab.column_names
    for c in RUNS_REQUIRED:
        if c not in cols:
            raise _err("runs.parquet", f"columns {cols[:8]}{'...' if len(cols) > 8 else ''}",
                       f"must have a column {c!r} (one row per run: run_id, the parameters, "
                       "status, ...)")
    bad = set(tab.column("status").to_pylist()) - set(STATUSES)
    if bad:
        raise _err("runs.parquet: status", sorted(map(str, bad))[0],
                   f"must be one of {list(STATUSES)}")


def _check_table1(t) -> None:
    if not isinstance(t, dict):
        raise _err("table1.json", type(t).__name__, "must be a JSON object")
    sc = t.get("scenarios")
    if not (isinstance(sc, list) and sc and all(isinstance(s, int) for s in sc)):
        raise _err("table1.json: scenarios", sc, "must be a list of scenario numbers")
    rows = t.get("rows")
    if not isinstance(rows, list):
        raise _err("table1.json: rows", rows, "must be a list")
    for i, r in enumerate(rows):
        w = f"table1.json: rows[{i}]"
        if not isinstance(r, dict):
            raise _err(w, r, "must be an object")
        if r.get("key") not in TABLE1_KEYS:
            raise _err(f"{w}.key", r.get("key"), f"must be one of {list(TABLE1_KEYS)}")
        if not isinstance(r.get("label"), str):
            raise _err(f"{w}.label", r.get("label"), "must be a text")
        mu = r.get("mu")
        if not (_is_num(mu) and mu > 0):
            raise _err(f"{w}.mu", mu, "must be a friction coefficient > 0 (1.0 or 3.0)")
        for part in ("cells", "paper"):
            v = r.get(part, {})
            if not isinstance(v, dict):
                raise _err(f"{w}.{part}", v, "must be an object {scenario: ...}")
        for s, c in r.get("cells", {}).items():
            if not (isinstance(c, dict) and isinstance(c.get("text"), str)):
                raise _err(f"{w}.cells.{s}", c, 'must be {"value": ..., "text": str}')
        for s, c in r.get("paper", {}).items():
            if not isinstance(c, str):
                raise _err(f"{w}.paper.{s}", c, "must be a text")


def _load_npz(p: Path, name: str) -> dict[str, Any]:
    try:
        with np.load(p, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - zipfile, ValueError (pickled), OSError
        raise _err(name, str(p), f"is not a readable .npz archive without pickles (it is "
                   f"{describe_file(p)}: {type(exc).__name__})") from None


def _scalar(a, where: str, kind: str):
    arr = np.asarray(a)
    if arr.shape != ():
        raise _err(where, f"shape {arr.shape}", f"must be a scalar ({kind})")
    if kind == "str":
        return str(arr)
    v = float(arr)
    if kind == "float" and not math.isfinite(v):
        raise _err(where, v, "must be a finite number")
    return v


def _vec(z: dict, key: str, where: str, cols: int | None = None, n: int | None = None):
    if key not in z:
        raise _err(where, "missing", f"the archive must hold {key!r}")
    a = np.asarray(z[key])
    if a.dtype.kind not in "fiub":
        raise _err(f"{where}", f"dtype {a.dtype}", "must be numeric")
    want = (1 if cols is None else 2)
    if a.ndim != want or (cols is not None and a.shape[1] != cols) or (
            n is not None and a.shape[0] != n):
        shape = f"({'n' if n is None else n},{'' if cols is None else f' {cols}'})"
        raise _err(where, f"shape {a.shape}", f"must have shape {shape}")
    return a.astype(float)


def _check_fig3(z: dict) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    for s in FIG3_SCENARIOS:
        if f"s{s}_t" not in z:
            continue
        w = f"fig3.npz: s{s}"
        t = _vec(z, f"s{s}_t", f"{w}_t")
        d = {"t": t, "q": _vec(z, f"s{s}_q", f"{w}_q", 5, t.size),
             "q_des": _vec(z, f"s{s}_q_des", f"{w}_q_des", 5, t.size),
             "end_s": _scalar(z.get(f"s{s}_end_s", np.nan), f"{w}_end_s", "float?"),
             "failure": _scalar(z.get(f"s{s}_failure", ""), f"{w}_failure", "str")}
        out[s] = d
    if not out:
        raise _err("fig3.npz", sorted(z)[:6], "must hold s1_t, s1_q, s1_q_des ... for at "
                   "least one of scenarios 1, 2, 3")
    return out


def _check_fig4(z: dict) -> dict[str, Any]:
    w = "fig4.npz"
    missing = [k for k in FIG4_ARRAYS if k not in z]
    if missing:
        raise _err(w, "missing " + ", ".join(missing), "the archive must hold "
                   + ", ".join(FIG4_ARRAYS))
    t = _vec(z, "t", f"{w}: t")
    st = _vec(z, "stride_t_start", f"{w}: stride_t_start")
    return {"t": t, "q": _vec(z, "q", f"{w}: q", 5, t.size),
            "q_des": _vec(z, "q_des", f"{w}: q_des", 5, t.size), "stride_t_start": st,
            "stride_energy_J": _vec(z, "stride_energy_J", f"{w}: stride_energy_J", n=st.size),
            "stride_cot": _vec(z, "stride_cot", f"{w}: stride_cot", n=st.size),
            **{k: _scalar(z[k], f"{w}: {k}", "float?")
               for k in ("gait_energy_J", "gait_cot", "speed_cm_s", "desired_speed_cm_s")}}


def _check_fig5(tab) -> dict[str, np.ndarray]:
    cols = tab.column_names
    missing = [c for c in FIG5_COLUMNS if c not in cols]
    if missing:
        raise _err("fig5.parquet", "missing " + ", ".join(missing),
                   "must have the columns " + ", ".join(FIG5_COLUMNS))
    out = {}
    for c in FIG5_COLUMNS:
        a = tab.column(c).to_numpy(zero_copy_only=False)
        try:
            out[c] = a.astype(bool if c == "fell" else float)
        except (TypeError, ValueError):
            raise _err(f"fig5.parquet: {c}", str(a.dtype), "must be numeric") from None
    return out


def _check_robustness(r) -> list[dict[str, Any]]:
    if not isinstance(r, list):
        raise _err("robustness.json", type(r).__name__, "must be a list of "
                   '{"knob", "unit", "threshold", "rule"}')
    for i, e in enumerate(r):
        w = f"robustness.json[{i}]"
        if not isinstance(e, dict):
            raise _err(w, e, "must be an object")
        for k in ("knob", "unit", "rule"):
            if not isinstance(e.get(k), str):
                raise _err(f"{w}.{k}", e.get(k), "must be a text")
        th = e.get("threshold")
        if th is not None and not _is_num(th):
            raise _err(f"{w}.threshold", th, "must be a number (or null: not found)")
    return r


GRID_FIELDS = ("scenario", "controller", "join", "friction_mu", "sigma_cm", "censored", "at",
               "at_failing")


def _check_rough_grid(r) -> list[dict[str, Any]]:
    if not isinstance(r, list):
        raise _err("rough_grid.json", type(r).__name__, "must be a list of cells")
    for i, c in enumerate(r):
        w = f"rough_grid.json[{i}]"
        if not isinstance(c, dict):
            raise _err(w, c, "must be an object")
        for k in GRID_FIELDS:
            if k not in c:
                raise _err(f"{w}.{k}", None, "is missing")
        mu = c["friction_mu"]
        if not (_is_num(mu) or mu == "inf"):
            raise _err(f"{w}.friction_mu", mu, 'must be a number or "inf"')
        c["friction_mu"] = math.inf if mu == "inf" else float(mu)
        if c["sigma_cm"] is not None and not _is_num(c["sigma_cm"]):
            raise _err(f"{w}.sigma_cm", c["sigma_cm"], "must be a number (or null)")
    return r


def load_study(study_dir: str | Path) -> Study:
    """Read and check a study directory; absent optional files are None (and listed in
    `Study.missing`). Raises ParameterError naming the file and field that is wrong."""
    d = Path(study_dir)
    st = Study(path=d, info=read_study_info(d))
    names = {"runs": "runs.parquet", "table1": "table1.json", "fig3": "fig3.npz",
             "fig4": "fig4.npz", "fig5": "fig5.parquet", "robustness": "robustness.json",
             "rough_grid": "rough_grid.json", "animation": "animation/result.npz"}
    for attr, name in names.items():
        p = d / name
        if not p.exists():
            st.missing.append(name)
            continue
        if not p.is_file():
            raise _err(name, str(p), f"must be a file (it is {describe_file(p)})")
        if attr == "runs":
            st.runs = _read_parquet(p, name)
            _check_runs(st.runs)
        elif attr == "table1":
            st.table1 = _read_json(p, name)
            _check_table1(st.table1)
        elif attr == "fig3":
            st.fig3 = _check_fig3(_load_npz(p, name))
        elif attr == "fig4":
            st.fig4 = _check_fig4(_load_npz(p, name))
        elif attr == "fig5":
            st.fig5 = _check_fig5(_read_parquet(p, name))
        elif attr == "robustness":
            st.robustness = _check_robustness(_read_json(p, name))
        elif attr == "rough_grid":
            st.rough_grid = _check_rough_grid(_read_json(p, name))
        elif attr == "animation":
            from ..simulator.result import SimulationResult

            st.animation = SimulationResult.load(p)
            sp = d / "animation" / "summary.json"
            if sp.is_file():
                s = _read_json(sp, "animation/summary.json")
                if not isinstance(s, dict):
                    raise _err("animation/summary.json", type(s).__name__,
                               "must be a JSON object")
                st.animation_summary = s
    return st
