"""The runs behind the paper's Figs. 3-4 and the animation (`figure_run`, a worker task
that returns the arrays with the run's row) and their files in a study folder
(`write_figures`: fig3.npz, fig4.npz, animation/)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .space import run_id
from .store import jsonable, write_json

FIG4_WINDOW_S = 3.0  # the steady window Fig. 4 shows, at the run's end


def _si_q(q: np.ndarray, p) -> np.ndarray:
    u = p.units
    cm, deg = u.factor("length_cm"), u.factor("angle_deg")
    return np.asarray(q, float)[:, :5] * np.array([cm, cm, deg, deg, cm])


def figure_run(point: dict[str, Any], kind: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """A run at the full control rate with its row and the arrays a figure needs
    ("fig3": t, q, q_des; "fig4": the steady window and per-stride energy; "animation":
    the result and summary files' content)."""
    from .._compiling import compile_seconds
    from ..scenarios import run_scenario
    from .runner import peak_rss_mb, scenario_kwargs, summary_row, worker_name

    c0, t0 = compile_seconds(), time.perf_counter()
    run = run_scenario(point["scenario"], **scenario_kwargs(point))
    row = {"run_id": run_id(point), **point, **summary_row(run.summary)}
    row.update(wall_s=time.perf_counter() - t0 - (compile_seconds() - c0), worker=worker_name(),
               peak_rss_mb=peak_rss_mb(), duration_s=point["duration_s"])
    res, p = run.result, run.result.params
    u = p.units
    payload: dict[str, Any] = {}
    if kind in ("fig3", "fig4"):
        dec = run.decisions()
        t = res.t * u.time_s
        q, qdes = _si_q(res.q, p), _si_q(dec["q_des"], p)
        if kind == "fig4":
            sel = t >= max(0.0, t[-1] - FIG4_WINDOW_S)
            t, q, qdes = t[sel], q[sel], qdes[sel]
        payload.update(t=t, q=q, q_des=qdes, end_s=res.end_time * u.time_s,
                       failure=res.failure_reason or "")
    if kind == "fig4":
        st = res.strides()
        half = st["t_start"] >= 0.5 * res.end_time  # the strides of the second half
        st = {k: np.asarray(v)[half] for k, v in st.items()}
        gait = run.gait
        payload.update(
            stride_t_start=st["t_start"] * u.time_s,
            stride_energy_J=st["positive_work"] * u.energy_J,
            stride_cot=np.asarray(st["cot"], float),
            gait_energy_J=float(gait.work_positive_J), gait_cot=float(gait.cot),
            stride_speed_cm_s=st["speed"] * u.factor("speed_cm"),
            speed_cm_s=float(run.summary["steady_speed_cm_s"]),
            speed_std_cm_s=float(run.summary["speed_std_cm_s"]),
            desired_speed_cm_s=float(run.summary["desired_speed_cm_s"]))
    if kind == "animation":
        import os
        import tempfile

        fd, tmp = tempfile.mkstemp(suffix=".npz")
        os.close(fd)
        try:
            res.save(tmp)
            payload["result_npz"] = Path(tmp).read_bytes()
        finally:
            os.unlink(tmp)
        payload["summary"] = jsonable(run.summary)
    return row, payload


def _save_npz(path: Path, arrays: dict[str, Any]) -> None:
    from ..io import atomic_write

    def w(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    atomic_write(path, w)


def write_figures(out: Path, payloads: dict[str, Any]) -> None:
    if all(f"fig3:{sc}" in payloads for sc in (1, 2, 3)):
        a: dict[str, Any] = {}
        for sc in (1, 2, 3):
            p = payloads[f"fig3:{sc}"]
            a.update({f"s{sc}_t": p["t"], f"s{sc}_q": p["q"], f"s{sc}_q_des": p["q_des"],
                      f"s{sc}_end_s": np.float64(p["end_s"]),
                      f"s{sc}_failure": np.str_(p["failure"])})
        _save_npz(out / "fig3.npz", a)
    if "fig4" in payloads:
        p = payloads["fig4"]
        _save_npz(out / "fig4.npz", {k: (np.str_(v) if isinstance(v, str) else np.asarray(v))
                                      for k, v in p.items()})
    if "animation" in payloads:
        from ..io import atomic_write

        p = payloads["animation"]
        d = out / "animation"
        atomic_write(d / "result.npz", lambda tmp: Path(tmp).write_bytes(p["result_npz"]))
        write_json(d / "summary.json", p["summary"])


