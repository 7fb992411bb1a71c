"""Threshold searches run on a `sweep.Farm`: a `Search` (a bisection and how a value becomes
runs, one per seed), the survival rule it counts, and the `Driver` that runs each point once
(the store's recorded row first) and feeds the answers back to the searches."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .bisection import Bisection
from .space import run_id, validate_point


@dataclass
class Search:
    """A bisection and how a value becomes runs: `points(x)` -> one point per seed (a value
    at which the seed does not matter gives one point, its outcome shared by every seed)."""

    name: str
    bisection: Bisection
    points: Callable[[float], list[dict[str, Any]]]
    n_seeds: int
    waiting: dict[float, dict[str, bool | None]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    rows: dict[float, list[dict[str, Any]]] = field(default_factory=dict)  # per value tried

    def values(self) -> list[float]:
        return self.bisection.pending()


def survived(row: dict[str, Any], min_progress: float) -> bool:
    """The survival of a search: no fall for the whole run, and on average at least
    `min_progress` of the desired speed (a robot trapped hopping in place in a pit of rough
    ground, or sliding back down a slope, is not crossing the terrain)."""
    if row["status"] != "ok":
        return False
    v, vd = row.get("average_speed_cm_s"), row.get("desired_speed_cm_s")
    if not min_progress or vd is None or vd <= 0:
        return True
    return v is not None and v >= min_progress * vd


class Driver:
    """Runs searches and single points on a `Farm`, each point once (the store first)."""

    def __init__(self, farm, echo: Callable[[str], None]) -> None:
        self.farm = farm
        self.store = farm.store
        self.echo = echo
        self.rows: dict[str, dict[str, Any]] = {}
        self.inflight: dict[str, list[Callable[[dict[str, Any]], None]]] = {}
        self.done_ids = self.store.done_ids()
        self.order: list[str] = []
        self._ordered: set[str] = set()
        self.n_runs = 0
        self.payloads: dict[str, Any] = {}
        self.notes: list[str] = []
        self.bar = None
        self.min_progress = 0.0

    def want(self, point: dict[str, Any], then: Callable[[dict[str, Any]], None],
             task: Callable | None = None, tag: str | None = None) -> None:
        """Run `point` (or take its recorded row) and call `then(row)`. `task` (a worker
        function returning (row, payload)) replaces the plain run; its payload lands in
        `payloads[tag]`."""
        point = validate_point(point)
        rid = run_id(point)
        if rid not in self._ordered:
            self._ordered.add(rid)
            self.order.append(rid)
        if task is None:
            if rid in self.rows:
                then(self.rows[rid])
                return
            if rid in self.done_ids and rid not in self.inflight:
                row = self.store.read_row(rid)
                self.rows[rid] = row
                then(row)
                return
            if rid in self.inflight:
                self.inflight[rid].append(then)
                return
        self.inflight.setdefault(rid, []).append(then)
        self.farm.submit(point, task=task, tag=tag)
        self.n_runs += 1
        if self.bar is not None:
            self.bar.total = (self.bar.total or 0) + 1
            self.bar.refresh()

    def run(self) -> None:
        while self.farm.pending:
            point, row, tag, payload = self.farm.next_done()
            rid = row["run_id"]
            if tag is not None:
                if payload is None:  # the figure's task failed: its run still counts
                    self.notes.append(f"{tag}: {row['error'].splitlines()[0]}")
                    if self.inflight.get(rid):
                        self.farm.submit(point)
                        continue
                else:
                    self.payloads[tag] = payload
            self.rows[rid] = row
            if self.bar is not None:
                self.bar.update(1)
            for cb in self.inflight.pop(rid, []):
                cb(row)

    # -- searches ---------------------------------------------------------------------------
    def search(self, s: Search, done: Callable[[Search], None]) -> None:
        def feed() -> None:
            if s.bisection.done:
                done(s)
                return
            for x in s.values():
                pts = s.points(x)
                s.waiting[x] = {}
                n = len(pts)
                for i, p in enumerate(pts):
                    self.want(p, lambda row, x=x, i=i, n=n: answer(x, i, n, row))

        def answer(x: float, i: int, n: int, row: dict[str, Any]) -> None:
            w = s.waiting[x]
            w[i] = survived(row, self.min_progress)
            s.rows.setdefault(x, []).append(row)
            if row["status"] == "error":
                s.notes.append(f"{s.name} at {x:g}: run {row['run_id']} raised "
                               f"({row['error'].splitlines()[0]}); counted as a fall")
            if len(w) == n:
                outs = [w[k] for k in range(n)]
                if n == 1 and s.n_seeds > 1:
                    outs = outs * s.n_seeds  # the seed does not matter here
                del s.waiting[x]
                s.bisection.tell(x, outs)
                feed()

        feed()


