"""Run a grid of parameters in parallel with dask.distributed: one Parquet row per run.

`Farm` owns the cluster connection and the study folder's `Store`: a `LocalCluster` of one
single-threaded worker process per core by default (the simulator's compiled loop holds the
GIL, so processes, not threads), or an existing scheduler (`scheduler="tcp://host:8786"`).
It submits points (`runner.run_point` on a worker), writes each finished row durably as it
arrives, answers from disk for runs already recorded, and turns a run that raised or a
worker that died (dask's KilledWorker, after `retries` re-tries on other workers) into a
row of status "error" with the reason; nothing of that ends the study.

`run_sweep` is the whole sweep: validate and expand the grid before any work, open or resume
the folder (a folder that holds a sweep of another grid is an error), run what is missing
with a progress bar, merge ``runs.parquet`` and write ``study.json``. Peak resident memory
is measured in every worker after every run (`peak_rss_mb` per row; the largest per worker
in study.json).
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from .runner import LOG_RATE_HZ, error_row, run_point
from .space import check_terrain_options_apply, expand, run_id
from .store import LOGS, RUNS, STUDY, Store, ids_hash, jsonable, utc_now, write_json

DEFAULT_RETRIES = 1  # a worker that dies during a run: the run is tried once more elsewhere
SCHEDULER_TIMEOUT_S = 20.0  # how long a scheduler address may take to answer


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


class Farm:
    """A dask client and a study folder: submit points, collect rows as they finish."""

    def __init__(self, out: str | os.PathLike, *, workers: int | None = None,
                 scheduler: str | None = None, keep_logs: bool = False,
                 retries: int = DEFAULT_RETRIES, log_rate_hz: float | None = LOG_RATE_HZ,
                 memory_limit: str | float | None = "auto") -> None:
        self.store = Store(out)
        self.keep_logs = keep_logs
        self.log_rate_hz = log_rate_hz
        self.cluster = None
        self._client = None
        self._how = (workers, scheduler, retries, memory_limit)
        self._futures: dict[Any, tuple[dict[str, Any], str | None]] = {}
        self._queue: deque = deque()
        self._ac = None

    @property
    def client(self):
        """The dask client, connected (a local cluster started) on first use."""
        if self._client is None:
            import dask
            from distributed import Client, LocalCluster

            workers, scheduler, retries, memory_limit = self._how
            if scheduler:
                self._client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s")
            else:
                n = workers or default_workers()
                # one task at a time per single-threaded worker: a worker that dies takes
                # only its own run with it
                with dask.config.set({"distributed.scheduler.allowed-failures": retries,
                                      "distributed.scheduler.worker-saturation": 1.0}):
                    self.cluster = LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=":0", silence_logs=logging.CRITICAL,
                        memory_limit=memory_limit, death_timeout=30)
                    self._client = Client(self.cluster)
        return self._client

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))

    def close(self) -> None:
        try:
            if self._client is not None:
                self._client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self) -> Farm:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- work -------------------------------------------------------------------------------
    def submit(self, point: dict[str, Any], *, task: Callable | None = None,
               tag: str | None = None) -> None:
        """Queue one validated point: `runner.run_point` on a worker, or `task(point, kind)`
        returning (row, payload) with kind = the part of `tag` before ':'. At most one run
        per worker thread is handed to the cluster at a time, so a worker that dies takes
        only the run it was doing with it."""
        self._queue.append((point, task, tag))
        self._fill()

    def _capacity(self) -> int:
        info = self.client.scheduler_info().get("workers", {})
        return max(1, sum(int(w.get("nthreads", 1)) for w in info.values()))

    def _fill(self) -> None:
        from distributed import as_completed

        cap = self._capacity() if self._queue else 0
        while self._queue and len(self._futures) < cap:
            point, task, tag = self._queue.popleft()
            rid = run_id(point)
            if task is None:
                log_dir = str(self.store.out / LOGS) if self.keep_logs else None
                fut = self.client.submit(run_point, point, log_dir, self.log_rate_hz,
                                         key=f"run-{rid}-{time.monotonic_ns()}", pure=False)
            else:
                fut = self.client.submit(task, point, (tag or "").split(":")[0],
                                         key=f"task-{rid}-{time.monotonic_ns()}", pure=False)
            self._futures[fut] = (point, tag)
            if self._ac is None:
                self._ac = as_completed([fut])
            else:
                self._ac.add(fut)

    @property
    def pending(self) -> int:
        return len(self._futures) + len(self._queue)

    def next_done(self) -> tuple[dict[str, Any], dict[str, Any], str | None, Any]:
        """Wait for the next finished submission: (its point; its row, written to disk; its
        tag; the task's payload, None if it failed)."""
        fut = next(self._ac)
        point, tag = self._futures.pop(fut)
        payload = None
        try:
            res = fut.result()
            row, payload = res if isinstance(res, tuple) else (res, None)
        except Exception as exc:  # noqa: BLE001 - the worker died, the task raised or was lost
            name = type(exc).__name__
            why = ("the worker died during the run" if name == "KilledWorker"
                   else "the task failed outside the run")
            row = error_row(point, f"{name}: {why}", str(exc)[:2000])
        fut.release()
        self.store.write_row(row)
        self._fill()
        return point, row, tag, payload

    def rows_as_completed(self) -> Iterable[dict[str, Any]]:
        while self.pending:
            yield self.next_done()[1]


def _bar(total: int, initial: int, enabled: bool | None):
    if enabled is None:
        try:
            enabled = sys.stderr.isatty()
        except (AttributeError, ValueError):
            enabled = False
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="runs", unit="run", file=sys.stderr,
                dynamic_ncols=True)


def check_sweep_dir(out: str | os.PathLike, option: str = "--out") -> Path:
    from ..io import check_output_dir

    return check_output_dir(option, out, (RUNS, STUDY))


def run_sweep(grid: Mapping[str, list[Any]], out: str | os.PathLike, *,
              fixed: Mapping[str, Any] | None = None, workers: int | None = None,
              scheduler: str | None = None, keep_logs: bool = False,
              progress: bool | None = None, retries: int = DEFAULT_RETRIES,
              command: str = "", title: str | None = None,
              echo: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every point of `grid` (name -> values; `fixed`: name -> one value) into the
    folder `out`, resuming what is there. Returns study.json's content."""
    t0 = time.perf_counter()
    say = echo or (lambda s: print(s, file=sys.stderr))
    points = expand(grid, fixed)  # every value and combination checked before any work
    if not points:
        raise ParameterError("grid", dict(grid), "holds no point")
    check_terrain_options_apply(grid, fixed or {}, points)
    out = check_sweep_dir(out)
    ids = [run_id(p) for p in points]
    farm = None
    if scheduler:  # connected before anything is written: a bad address leaves nothing
        farm = Farm(out, scheduler=scheduler, keep_logs=keep_logs, retries=retries)
        try:
            _ = farm.client
        except Exception as e:  # noqa: BLE001 - what answers at a bad address varies
            farm.close()
            raise ParameterError("scheduler", scheduler, "no dask scheduler answers there "
                                 f"({type(e).__name__}: {str(e).splitlines()[0][:120]})"
                                 ) from None
    store = Store(out)
    try:
        manifest = store.open("sweep", grid, fixed or {}, ids_hash(ids), len(ids))
    except BaseException:
        if farm is not None:
            farm.close()
        raise
    done = store.done_ids()
    todo = [p for p, r in zip(points, ids, strict=True) if r not in done]
    n_done0 = len(points) - len(todo)
    bar = None
    try:
        if todo:
            farm = farm or Farm(out, workers=workers, scheduler=scheduler,
                                keep_logs=keep_logs, retries=retries)
            say(f"monopod sweep: {len(todo)} runs to do"
                + (f" ({n_done0} already recorded in {out})" if n_done0 else "")
                + f" on {farm.n_workers} workers")
            bar = _bar(len(points), n_done0, progress)
            for p in todo:
                farm.submit(p)
            for row in farm.rows_as_completed():
                if bar is not None:
                    bar.update(1)
                    if row["status"] == "error":
                        bar.write(f"run {row['run_id']} error: {row['error'].splitlines()[0]}")
    except KeyboardInterrupt:
        n = len(store.done_ids() & set(ids))
        say(f"monopod sweep: interrupted; {n} of {len(ids)} runs are recorded in "
            f"{out / 'parts'}; run the same command again to resume")
        raise
    finally:
        if bar is not None:
            bar.close()
        if farm is not None:
            farm.close()
    wall = time.perf_counter() - t0
    store.close_session(manifest, wall, len(store.done_ids()))
    n = store.merge(order=ids)
    study = write_study(out, kind="sweep", title=title or "parameter sweep", command=command,
                        grid=grid, fixed=fixed or {}, manifest=manifest)
    say(f"monopod sweep: {n} runs in {out / RUNS} ({study['n_errors']} errors, "
        f"{study['n_fell']} falls); wall {wall:.1f} s this session")
    return study


def write_study(out: Path, *, kind: str, title: str, command: str, grid: Mapping[str, Any],
                fixed: Mapping[str, Any], manifest: dict[str, Any], quick: bool = False,
                rules: Mapping[str, str] | None = None,
                extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """study.json of the folder from its runs.parquet and manifest."""
    import pyarrow.parquet as pq

    from .. import __version__

    t = pq.read_table(out / RUNS, columns=["status", "worker", "peak_rss_mb", "wall_s"])
    status = t.column("status").to_pylist()
    workers: dict[str, float] = {}
    for w, m in zip(t.column("worker").to_pylist(), t.column("peak_rss_mb").to_pylist(),
                    strict=True):
        if w and m is not None:
            workers[w] = max(workers.get(w, 0.0), float(m))
    run_wall = [w for w in t.column("wall_s").to_pylist() if w is not None]
    study = {
        "format": "monopod-study", "version": 1, "kind": kind, "title": title,
        "command": command, "created_utc": manifest.get("created_utc", utc_now()),
        "finished_utc": utc_now(),
        # every session's wall time; a killed one's at most the time to the next start
        "wall_s": sum(s.get("wall_s") or s.get("wall_s_at_most") or 0.0
                      for s in manifest.get("sessions", [])),
        "sessions": manifest.get("sessions", []),
        "quick": bool(quick), "package_version": __version__, "rules": dict(rules or {}),
        "grid": jsonable(dict(grid)), "fixed": jsonable(dict(fixed)),
        # failed: did not end well (fell or error), as the report reads it
        "n_runs": len(status), "n_failed_runs": len(status) - status.count("ok"),
        "n_fell": status.count("fell"), "n_errors": status.count("error"),
        "n_ok": status.count("ok"),
        "run_wall_s_total": sum(run_wall),
        "worker_peak_rss_mb": workers,
        "max_worker_peak_rss_mb": max(workers.values()) if workers else None,
    }
    if extra:
        study.update(jsonable(dict(extra)))
    write_json(out / STUDY, study)
    return study
