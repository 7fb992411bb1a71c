"""Benchmark: sweep throughput (runs per minute) on 1 and 2 local dask workers, the peak
resident memory of every worker, and what the store costs per row.

    PYTHONPATH=src python benchmarks/bench_sweep.py [--runs 16] [--duration 150] [--workers 1,2]

For each worker count: a `LocalCluster` is started (timed: "startup"), every worker does
one short warm-up run (numba kernels loaded from the cache, the gait library read), then
`--runs` runs of scenario 5 (the paper's full controller) for `--duration` s each are
timed from submission to the last row written: desired speeds 9 .. 20 cm/s on slopes of
-5, 0, +5 deg, friction mu = 1, the sweep's log rate (10 Hz). Throughput = runs / that
wall time; per run the worker's peak RSS (ru_maxrss) after it. Then the store: `--rows`
synthetic rows of the real schema written as parts and merged into runs.parquet (time per
row, bytes per row), the figure that decides whether 10 000 runs fit.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from monopod.experiments.runner import peak_rss_mb
from monopod.experiments.space import expand, run_id
from monopod.experiments.store import Store
from monopod.experiments.sweep import Farm


def load() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover
        return "?"


def bench_workers(n_workers: int, n_runs: int, duration: float, tmp: Path) -> dict:
    speeds = [9.0, 12.0, 14.5, 17.0, 20.0, 25.0]
    slopes = [-5.0, 0.0, 5.0]
    grid_pts = expand({"speed_cm_s": speeds, "slope_deg": slopes}, {"duration_s": duration})
    pts = (grid_pts * (1 + n_runs // len(grid_pts)))[:n_runs]
    # distinct run ids (the store keys rows by id): vary the unused terrain seed on repeats
    pts = [dict(p, seed=i) for i, p in enumerate(pts)]
    out = tmp / f"w{n_workers}"
    t0 = time.perf_counter()
    farm = Farm(out, workers=n_workers)
    nw = farm.n_workers
    startup = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(nw):  # warm-up: one short run per worker
        farm.submit(expand({"seed": [10_000 + i]}, {"duration_s": 0.5})[0])
    for _ in farm.rows_as_completed():
        pass
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    for p in pts:
        farm.submit(p)
    rows = list(farm.rows_as_completed())
    wall = time.perf_counter() - t0
    farm.close()
    per_worker: dict[str, float] = {}
    for r in rows:
        per_worker[r["worker"]] = max(per_worker.get(r["worker"], 0.0), r["peak_rss_mb"])
    status = [r["status"] for r in rows]
    return {
        "workers": nw, "startup_s": startup, "warmup_s": warm, "runs": len(rows),
        "wall_s": wall, "runs_per_min": 60.0 * len(rows) / wall,
        "sim_s_per_wall_s": len(rows) * duration / wall,
        "run_wall_mean_s": sum(r["wall_s"] for r in rows) / len(rows),
        "peak_rss_mb": per_worker, "ok": status.count("ok"), "fell": status.count("fell"),
        "errors": status.count("error"),
    }


def bench_store(n_rows: int, tmp: Path) -> dict:
    pts = expand({"seed": list(range(n_rows))}, {"duration_s": 150.0})
    row0 = None
    store = Store(tmp / "store")
    t0 = time.perf_counter()
    for p in pts:
        row = {"run_id": run_id(p), **p, "status": "ok", "failure_reason": "", "error": "",
               "end_time_s": 150.0, "strides": 497, "steady_speed_cm_s": 14.47,
               "speed_std_cm_s": 0.07, "desired_speed_cm_s": 14.5,
               "average_speed_cm_s": 14.4, "distance_cm": 2160.0,
               "energy_per_stride_J": 0.79, "steady_energy_per_stride_J": 0.79,
               "gait_energy_per_stride_J": 0.555, "cot": 0.52, "max_friction_ratio": 0.4,
               "peak_tau_hip_Nm": 2.1, "peak_force_leg_N": 64.0, "slip_distance_cm": 0.0,
               "terrain": "flat", "wall_s": 1.0, "worker": "host:1234", "peak_rss_mb": 250.0}
        row0 = row0 or row
        store.write_row(row)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    n = store.merge()
    t_merge = time.perf_counter() - t0
    size = (store.out / "runs.parquet").stat().st_size
    rss0 = peak_rss_mb()
    import pyarrow.parquet as pq

    table = pq.read_table(store.out / "runs.parquet")
    return {"rows": n, "write_ms_per_row": 1e3 * t_write / n,
            "merge_ms_per_row": 1e3 * t_merge / n, "bytes_per_row": size / n,
            "table_bytes_in_memory_per_row": table.nbytes / n, "client_peak_rss_mb": rss0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=150.0, help="simulated s per run")
    ap.add_argument("--workers", default="1,2", help="worker counts, comma-separated")
    ap.add_argument("--rows", type=int, default=2000, help="synthetic rows for the store")
    a = ap.parse_args()
    print(f"bench_sweep: {os.cpu_count()} cores, load {load()}")
    print(f"{a.runs} runs of scenario 5, {a.duration:g} s each (speeds 9-25 cm/s, slopes -5, "
          "0, +5 deg, mu = 1, log 10 Hz)\n")
    print("| workers | startup s | warm-up s | wall s | runs/min | sim s per wall s | "
          "mean run s | peak RSS per worker MB | ok/fell/error |")
    print("|---:|---:|---:|---:|---:|---:|---:|---|---|")
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as d:
        tmp = Path(d)
        res = []
        for w in (int(x) for x in a.workers.split(",")):
            r = bench_workers(w, a.runs, a.duration, tmp)
            res.append(r)
            rss = ", ".join(f"{v:.0f}" for v in sorted(r["peak_rss_mb"].values()))
            print(f"| {r['workers']} | {r['startup_s']:.1f} | {r['warmup_s']:.1f} | "
                  f"{r['wall_s']:.1f} | {r['runs_per_min']:.1f} | "
                  f"{r['sim_s_per_wall_s']:.0f} | {r['run_wall_mean_s']:.2f} | {rss} | "
                  f"{r['ok']}/{r['fell']}/{r['errors']} |", flush=True)
        if len(res) >= 2:
            print(f"\nspeed-up {res[-1]['workers']} vs {res[0]['workers']} workers: "
                  f"{res[-1]['runs_per_min'] / res[0]['runs_per_min']:.2f}")
        s = bench_store(a.rows, tmp)
        print(f"\nstore: {s['rows']} rows written as parts in {s['write_ms_per_row']:.2f} ms "
              f"per row, merged in {s['merge_ms_per_row']:.2f} ms per row; runs.parquet "
              f"{s['bytes_per_row']:.0f} B per row on disk, "
              f"{s['table_bytes_in_memory_per_row']:.0f} B per row in memory "
              f"(10 000 runs: {1e4 * s['bytes_per_row'] / 2**20:.1f} MiB on disk, "
              f"{1e4 * s['table_bytes_in_memory_per_row'] / 2**20:.1f} MiB in memory); "
              f"client peak RSS {s['client_peak_rss_mb']:.0f} MB")
    print(f"load at the end {load()}")


if __name__ == "__main__":
    main()
