"""The rows of a study on disk: durable while it runs, one table when it ends.

While a sweep runs, each finished run is one small Parquet file ``parts/<run_id>.parquet``,
written atomically (a temporary file, fsync, rename: a kill leaves either the whole row or
nothing). A killed sweep therefore resumes from what is on disk: a run whose part exists is
not run again, one without is (its result was never recorded), and since a part is named
by its run id no row can be there twice. `merge` joins the parts and the rows of an earlier
``runs.parquet`` into a new ``runs.parquet`` (pyarrow; the column types unified, rows in the
order asked for), then removes the parts it holds (about 13 kB each: a finished study of
10 000 runs is one file of about 1.5 MB). A later session reads recorded rows from both.

``sweep.json`` (the manifest) is written before the first run: the grid, the fixed values
and the hash of the set of run ids, so a second sweep into the same folder resumes only if
it asks for the same runs, and the wall time of every session.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import MonopodError, ParameterError
from ..io import atomic_write

MANIFEST = "sweep.json"
PARTS = "parts"
RUNS = "runs.parquet"
STUDY = "study.json"
LOGS = "logs"


def jsonable(v: Any) -> Any:
    """JSON without NaN/inf literals: inf as "inf", NaN as None; tuples as lists."""
    if isinstance(v, float):
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(v, Mapping):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if hasattr(v, "item") and callable(v.item):  # numpy scalars
        return jsonable(v.item())
    return v


def write_json(path: Path, data: Any) -> None:
    text = json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def ids_hash(ids: Iterable[str]) -> str:
    return hashlib.sha256("\n".join(sorted(ids)).encode()).hexdigest()[:16]


def utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


class Store:
    """The rows of one study folder: the parts of runs not yet merged, and runs.parquet."""

    def __init__(self, out: str | os.PathLike) -> None:
        self.out = Path(out)
        self.parts = self.out / PARTS
        self._merged: dict[str, int] | None = None  # run id -> row of runs.parquet
        self._merged_table = None

    # -- rows -------------------------------------------------------------------------------
    def part_ids(self) -> set[str]:
        if not self.parts.is_dir():
            return set()
        return {p.stem for p in self.parts.glob("*.parquet") if not p.name.startswith(".")}

    def _load_merged(self) -> dict[str, int]:
        if self._merged is None:
            import pyarrow.parquet as pq

            p = self.out / RUNS
            if p.is_file():
                self._merged_table = pq.read_table(p)
                ids = self._merged_table.column("run_id").to_pylist()
                self._merged = {r: i for i, r in enumerate(ids)}
            else:
                self._merged = {}
        return self._merged

    def done_ids(self) -> set[str]:
        """Every run recorded: in a part or in runs.parquet."""
        return self.part_ids() | set(self._load_merged())

    def write_row(self, row: dict[str, Any]) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([row])
        path = self.parts / f"{row['run_id']}.parquet"
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        return path

    def read_row(self, rid: str) -> dict[str, Any]:
        import pyarrow.parquet as pq

        p = self.parts / f"{rid}.parquet"
        if p.is_file():
            return pq.read_table(p).to_pylist()[0]
        i = self._load_merged()[rid]
        return self._merged_table.slice(i, 1).to_pylist()[0]

    def rows(self, order: Iterable[str] | None = None, only: bool = False):
        """Every recorded row as one pyarrow table (types unified; a part wins over an
        older merged row), in `order` (run ids) first; with `only`, just those."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = self.part_ids()
        merged = self._load_merged()
        ids = parts | set(merged)
        ordered = list(dict.fromkeys(r for r in (order or []) if r in ids))
        if not only:
            seen = set(ordered)
            ordered += sorted(ids - seen)
        if not ordered:
            return None
        tables = []
        for r in ordered:
            if r in parts:
                tables.append(pq.read_table(self.parts / f"{r}.parquet"))
            else:
                tables.append(self._merged_table.slice(merged[r], 1))
        return pa.concat_tables(tables, promote_options="permissive")

    def merge(self, order: Iterable[str] | None = None, only: bool = False) -> int:
        """Write runs.parquet from every recorded row (with `only`, the runs of `order`),
        then delete the parts it now holds; the number of rows. A kill at any point leaves
        every row on disk: the parts go only after runs.parquet is complete."""
        import pyarrow.parquet as pq

        table = self.rows(order, only)
        if table is None:
            return 0
        ids = table.column("run_id").to_pylist()
        if len(set(ids)) != len(ids):  # pragma: no cover - one row per run id by construction
            raise MonopodError(f"{self.out}: a run id appears twice among the rows")
        atomic_write(self.out / RUNS, lambda tmp: pq.write_table(table, tmp))
        self._merged = None
        self._merged_table = None
        for r in set(ids) & self.part_ids():
            (self.parts / f"{r}.parquet").unlink(missing_ok=True)
        try:
            self.parts.rmdir()
        except OSError:  # not empty (runs of no interest to this study) or absent
            pass
        return table.num_rows

    def remove_temporaries(self) -> int:
        """Delete the temporary files a killed session left (never a finished part)."""
        n = 0
        for d in (self.out, self.parts):
            if d.is_dir():
                for p in d.glob(".*.tmp*"):
                    p.unlink(missing_ok=True)
                    n += 1
        return n

    # -- the manifest -----------------------------------------------------------------------
    def read_manifest(self) -> dict[str, Any] | None:
        p = self.out / MANIFEST
        if not p.is_file():
            return None
        try:
            return json.loads(p.read_text())
        except json.JSONDecodeError as exc:
            raise ParameterError("--out", str(self.out), f"holds a damaged {MANIFEST} ({exc}); "
                                 "remove it or choose another folder") from None

    def open(self, kind: str, grid: Mapping[str, Any], fixed: Mapping[str, Any],
             key: str, n_runs: int | None, option: str = "--out") -> dict[str, Any]:
        """Start or resume the study in this folder; `key` identifies what it runs (a
        sweep: `ids_hash` of its run ids). A folder that holds another study is an error
        naming `option`."""
        h = key
        m = self.read_manifest()
        if m is None:
            if self.done_ids() or (self.out / RUNS).exists():
                raise ParameterError(option, str(self.out), "holds runs of a study without "
                                     f"its {MANIFEST}; choose an empty folder")
            m = {"format": "monopod-sweep", "version": 1, "kind": kind,
                 "grid": jsonable(dict(grid)), "fixed": jsonable(dict(fixed)),
                 "ids_hash": h, "n_runs": n_runs, "created_utc": utc_now(),
                 "sessions": []}
        elif m.get("format") != "monopod-sweep" or m.get("ids_hash") != h or m.get(
                "kind") != kind:
            raise ParameterError(option, str(self.out), f"holds a {m.get('kind', 'other')} "
                                 f"study of another grid ({m.get('n_runs')} runs of "
                                 f"{_grid_text(m.get('grid'))}, fixed "
                                 f"{m.get('fixed')}); to resume it repeat its command, "
                                 "else choose another folder")
        self.remove_temporaries()
        now = utc_now()
        for ses in m["sessions"]:
            if ses.get("wall_s") is None:  # killed: it lasted at most until now
                ses["interrupted"] = True
                ses["wall_s_at_most"] = (_dt.datetime.fromisoformat(now)
                                         - _dt.datetime.fromisoformat(ses["started_utc"])
                                         ).total_seconds()
        m["sessions"].append({"started_utc": now, "wall_s": None})
        write_json(self.out / MANIFEST, m)
        return m

    def close_session(self, m: dict[str, Any], wall_s: float, done: int) -> None:
        m["sessions"][-1].update(wall_s=wall_s, runs_recorded=done)
        write_json(self.out / MANIFEST, m)


def _grid_text(grid: Any) -> str:
    if not isinstance(grid, dict):
        return str(grid)
    return ", ".join(f"{k}={v}" for k, v in grid.items()) or "(one point)"
