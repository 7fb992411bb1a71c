"""Why it falls, measured: per fall on rough ground, the cause and what came before it.

`analyse_run` reads one finished scenario run (logged at every control tick) and returns, in
SI: the recorded cause of the fall (the simulator's failure reason) and whether the foot
slid within `SLIDE_WINDOW_S` before it; the slope of the face of every landing against the
friction cone (half-angle atan mu) and of the last one; the touch-down time error against the
gait (the time from the flight's apex to the touch-down minus the tracked gait's, positive:
late, i.e. lower ground than expected); and the tracking errors the law itself sees (its own
q_des replayed on the logged ticks): the leg length's largest error in each stance and the
pitch's largest error in each stride, for the `LAST_STRIDES` strides before the fall against
the median of the earlier strides of the run; and where each landing's contact point lies
against the ground's risers (`landing_place`: within `NEAR_CM` of ground that rises or drops
by more than `RISE_CM`, ahead or behind), for all landings and for the last one.

`fall_study` runs the grid (scenarios x joins x seeds; each scenario at its own sigma) one
run at a time, appending one JSON line per run to OUT/falls.jsonl as it finishes (a killed
study resumes where it stopped), and `fall_tables` turns the lines into the two Markdown
tables of docs/rough-ground.md: one row per fall, and one summary row per cell.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError

SLIDE_WINDOW_S = 0.3  # a slide this close before a fall is reported with it
ONSET_DEG = 10.0  # the fall's onset: the first stride whose pitch error exceeds this
LAST_STRIDES = 3  # strides before the fall whose errors are reported
JOINS = ("linear", "steps")
# a landing this close to a change of ground this large is at a riser (or a steep face)
NEAR_CM, RISE_CM = 0.3, 0.2
PLACES = ("rise ahead", "drop ahead", "drop behind", "rise behind", "clear")
PAPER_SIGMA_CM = {4: 4.06, 5: 2.32}

CAUSES = {  # the simulator's failure reasons, in short words
    "main body closer to the terrain than half the rest leg length": "body low",
    "|phi| > 90 deg": "pitch",
    "leg shorter than half its rest length": "leg short",
    "leg longer than 1.5 times its rest length": "leg long",
    "non-finite state": "non-finite",
    "Zeno: more than 16 contact events in one control tick": "Zeno",
    "integrator step size underflow": "step underflow",
    "singular mass matrix": "singular",
}


def short_cause(reason: str) -> str:
    if reason.startswith("inconsistent contact"):
        return "inconsistent contact"
    return CAUSES.get(reason, reason or "-")


def rough_terrain(sigma_cm: float, seed: int, join: str = "linear"):
    """Gaussian rough ground (the paper's 2.9 cm spacing) joined `join` ("linear", or
    "steps" where the terrain module offers it)."""
    from ..terrain_spec import make_terrain

    if join not in JOINS:
        raise ParameterError("join", join, f"must be one of {list(JOINS)}")
    return make_terrain("rough", sigma_cm=sigma_cm, seed=seed, join=join)


def landing_place(terrain, x: float, cm: float) -> str:
    """Where a contact point at x lies against the ground around it (`PLACES`, the first that
    holds): the ground within NEAR_CM ahead rises more than RISE_CM above it (the foot at the
    bottom of a riser ahead), or drops (the foot on a tread's front edge); the same behind;
    else clear. cm: the length unit's factor to centimetres."""
    near, rise = NEAR_CM / cm, RISE_CM / cm
    h0 = float(terrain.height(x))
    ahead = np.asarray(terrain.height(np.linspace(x, x + near, 7)[1:]), float) - h0
    behind = np.asarray(terrain.height(np.linspace(x - near, x, 7)[:-1]), float) - h0
    for d, name in ((ahead.max(), "rise ahead"), (-ahead.min(), "drop ahead"),
                    (-behind.min(), "drop behind"), (behind.max(), "rise behind")):
        if d > rise:
            return name
    return "clear"


def _slope_deg(nx: float, ny: float) -> float:
    """The face's slope from its upward normal, positive rising in +x [deg]."""
    return math.degrees(math.atan2(-nx, ny))


def analyse_run(run, mu: float | None) -> dict[str, Any]:
    """The fall record of one `scenarios.ScenarioRun` (logged at every tick)."""
    from ..simulator import core
    from ..simulator.result import stride_touchdowns

    res = run.result
    p = res.params
    u = p.units
    ts, cm, deg = u.time_s, u.factor("length_cm"), u.factor("angle_deg")
    gait = run.gait
    t_fall_nom = gait.durations["flight"] - float(gait.info["t_apex"])
    cone_deg = 90.0 if mu is None or not math.isfinite(mu) else math.degrees(math.atan(mu))
    kind, t_ev = res.ev_kind, res.ev_t
    td = np.flatnonzero(kind == core.K_TOUCHDOWN)
    slopes = np.array([_slope_deg(res.ev_info[k, core.I_NX], res.ev_info[k, core.I_NY])
                       for k in td])
    outside = np.abs(slopes) > cone_deg
    places = [landing_place(res.terrain, float(res.ev_info[k, core.I_PCX]), cm) for k in td]
    # touch-down time errors of the stride-starting touch-downs
    starts = stride_touchdowns(kind, t_ev)
    apex_t = t_ev[kind == core.K_APEX]
    td_err = []
    for k in starts:
        prev = apex_t[apex_t < t_ev[k]]
        td_err.append((t_ev[k] - prev[-1] - t_fall_nom) * ts * 1e3 if prev.size else math.nan)
    td_err = np.asarray(td_err)
    # the law's own tracking errors per stride
    dec = run.decisions()
    q_des = dec["q_des"]
    t = res.t
    e_l = np.abs(res.q[:, 4] - q_des[:, 4]) * cm
    e_phi = np.abs(res.q[:, 2] - q_des[:, 2]) * deg
    stance = res.phase == 1
    bounds = list(t_ev[starts]) + [res.end_time]
    per_l, per_phi = [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        sel = (t >= a) & (t < b)
        sl = sel & stance
        per_l.append(float(e_l[sl].max()) if np.any(sl) else math.nan)
        per_phi.append(float(e_phi[sel].max()) if np.any(sel) else math.nan)
    per_l, per_phi = np.asarray(per_l), np.asarray(per_phi)
    fell = res.failed
    rec: dict[str, Any] = {
        "fell": bool(fell), "t_end_s": float(res.end_time * ts),
        "cause": short_cause(res.failure_reason) if fell else "",
        "strides": int(max(starts.size - 1, 0)),
        "landings": int(td.size),
        "landings_outside_cone_pct": float(100.0 * outside.mean()) if td.size else math.nan,
        "landing_slope_abs_median_deg": float(np.median(np.abs(slopes))) if td.size else
        math.nan,
        "cone_deg": cone_deg,
        "landing_places_pct": {pl: float(100.0 * places.count(pl) / len(places))
                               for pl in PLACES} if places else {},
        "td_err_rms_ms": float(np.sqrt(np.nanmean(td_err**2))) if np.any(np.isfinite(td_err))
        else math.nan,
        "dl_median_cm": float(np.nanmedian(per_l)) if np.any(np.isfinite(per_l)) else math.nan,
        "dphi_median_deg": float(np.nanmedian(per_phi)) if np.any(np.isfinite(per_phi))
        else math.nan,
    }
    if fell:
        # the onset: the first stride whose pitch error exceeds ONSET_DEG (the body's
        # recovery failing), its landing and what happened in it
        big = np.flatnonzero(per_phi > ONSET_DEG)
        if big.size:
            j = int(big[0])
            k_td = starts[j] if j < starts.size else None
            a_t = bounds[j]
            b_t = bounds[j + 1]
            if k_td is not None:
                s_on = _slope_deg(res.ev_info[k_td, core.I_NX], res.ev_info[k_td, core.I_NY])
            else:
                s_on = math.nan
            sl = (kind == core.K_SLIDE) & (t_ev >= a_t) & (t_ev < b_t)
            rec.update(onset_before_s=float((res.end_time - a_t) * ts),
                       onset_slope_deg=s_on,
                       onset_outside_cone=bool(abs(s_on) > cone_deg) if math.isfinite(s_on)
                       else False,
                       onset_td_err_ms=float(td_err[j]) if j < td_err.size else math.nan,
                       onset_slid=bool(np.any(sl)),
                       onset_dl_cm=float(per_l[j - 1]) if j >= 1 else math.nan)
        else:
            rec.update(onset_before_s=math.nan, onset_slope_deg=math.nan,
                       onset_outside_cone=False, onset_td_err_ms=math.nan, onset_slid=False,
                       onset_dl_cm=math.nan)
        t_f = res.end_time
        before = td[t_ev[td] <= t_f]
        last = before[-1] if before.size else None
        if last is not None:
            s_last = _slope_deg(res.ev_info[last, core.I_NX], res.ev_info[last, core.I_NY])
            rec.update(last_slope_deg=s_last, last_outside_cone=bool(abs(s_last) > cone_deg),
                       last_landing_before_s=float((t_f - t_ev[last]) * ts),
                       last_place=places[int(np.flatnonzero(td == last)[0])])
        else:
            rec.update(last_slope_deg=math.nan, last_outside_cone=False,
                       last_landing_before_s=math.nan, last_place="-")
        slides = t_ev[(kind == core.K_SLIDE) & (t_ev <= t_f)]
        rec["slide_before_s"] = float((t_f - slides[-1]) * ts) if slides.size else math.nan
        rec["slid"] = bool(slides.size and (t_f - slides[-1]) * ts <= SLIDE_WINDOW_S)
        n = LAST_STRIDES
        rec["td_err_last_ms"] = [float(v) for v in td_err[-n:]]
        # the stride in progress at the fall and the ones before it
        rec["dl_last_cm"] = [float(v) for v in per_l[-n:]]
        rec["dphi_last_deg"] = [float(v) for v in per_phi[-n:]]
        early_l, early_phi = per_l[:-n], per_phi[:-n]
        rec["dl_before_median_cm"] = (float(np.nanmedian(early_l))
                                      if np.any(np.isfinite(early_l)) else math.nan)
        rec["dphi_before_median_deg"] = (float(np.nanmedian(early_phi))
                                         if np.any(np.isfinite(early_phi)) else math.nan)
    return rec


def _key(sc: int, join: str, sigma: float, seed: int, mu: float | None, controller: str,
         levers: Any = None) -> str:
    k = [sc, join, round(sigma, 6), seed, mu if mu is None or math.isfinite(mu) else "inf",
         controller]
    if isinstance(levers, dict):  # a learned policy's network digest
        k.append(levers)
    elif levers is not None:  # the tuned controller's levers: another file is another run
        from dataclasses import asdict

        k.append(asdict(levers))
    return json.dumps(k, sort_keys=True)


def fall_study(out: str | Path, *, scenarios: Sequence[int] = (4, 5),
               joins: Sequence[str] = ("linear",), seeds: Iterable[int] = range(10),
               sigma_cm: dict[int, float] | None = None, mu: float | None = 1.0,
               duration_s: float = 150.0, controller: str = "paper",
               tuned: dict[int, Any] | None = None, policy: str | None = None,
               progress: bool | None = None) -> list[dict[str, Any]]:
    """Run the grid, appending to OUT/falls.jsonl (resumes); every record of the grid.
    tuned: the tuned controller's levers per scenario (`control.tuned.TunedConfig`; default
    the tuned preset). controller "learned": a learned policy (scenario 5 only), the file
    `policy` (default `learning.policy.load_policy`'s); its leg and pitch errors are against
    the paper's law's desired trajectory (the gait the policy starts from)."""
    from ..scenarios import check_controller, run_scenario

    sig = dict(PAPER_SIGMA_CM)
    sig.update(sigma_cm or {})
    seeds = list(seeds)
    pol = None
    if controller == "learned":
        from ..learning.policy import load_policy

        pol = load_policy(policy)  # checked before any run
        if list(scenarios) != [5]:
            raise ParameterError("scenarios", list(scenarios), "the learned controller "
                                 "runs scenario 5's task only: --scenarios 5")
    elif policy is not None:
        raise ParameterError("policy", policy, "applies to controller 'learned'")
    for sc in scenarios:
        if pol is None:
            check_controller(controller, sc)
        if sc not in sig:
            raise ParameterError("scenario", sc, "must be 4 or 5 (rough ground)")
    if controller == "tuned":
        from ..control.tuned import tuned_preset

        tuned = {sc: (tuned or {}).get(sc) or tuned_preset(scenario=sc) for sc in scenarios}
    elif tuned:
        raise ParameterError("tuned", "levers", "apply to controller 'tuned'")
    lev = tuned or {}
    if pol is not None:  # another network is another run
        lev = {5: {"policy_sha256": pol.meta["net_sha256"]}}
    for j in joins:
        rough_terrain(1.0, 0, j)  # the join, checked before any run
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "falls.jsonl"
    done: dict[str, dict[str, Any]] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill: run again
            done[r["key"]] = r
    grid = [(sc, j, sig[sc], s) for sc in scenarios for j in joins for s in seeds]
    todo = [g for g in grid if _key(*g, mu, controller, lev.get(g[0])) not in done]
    bar = None
    if progress or (progress is None and sys.stderr.isatty()):
        from tqdm import tqdm

        bar = tqdm(total=len(grid), initial=len(grid) - len(todo), desc="falls", unit="run",
                   file=sys.stderr)
    try:
        for sc, j, sg, s in todo:
            t0 = time.perf_counter()
            ter, fr = rough_terrain(sg, s, j), math.inf if mu is None else mu
            if pol is not None:
                from ..learning.evaluate import run_learned

                run = run_learned(pol, terrain=ter, duration_s=duration_s, friction=fr)
            else:
                run = run_scenario(sc, terrain=ter, duration_s=duration_s, friction=fr,
                                   controller=controller, tuned=lev.get(sc))
            rec = analyse_run(run, mu)
            rec.update(key=_key(sc, j, sg, s, mu, controller, lev.get(sc)), scenario=sc, join=j,
                       sigma_cm=sg, seed=s, mu=mu if mu is None or math.isfinite(mu) else None,
                       controller=controller, duration_s=duration_s,
                       wall_s=time.perf_counter() - t0)
            with path.open("a") as f:
                f.write(json.dumps(rec, allow_nan=True) + "\n")
            done[rec["key"]] = rec
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return [done[_key(*g, mu, controller, lev.get(g[0]))] for g in grid]


def _f(v, fmt: str = "%.1f") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt % v


def _lst(vs, fmt: str = "%.1f") -> str:
    return ", ".join(_f(v, fmt) for v in vs) if vs else "-"


def fall_tables(records: Sequence[dict[str, Any]]) -> str:
    """The Markdown tables of a fall study: one summary row per cell, one row per fall."""
    cells: dict[tuple, list[dict[str, Any]]] = {}
    for r in records:
        cells.setdefault((r["scenario"], r["join"], r["sigma_cm"], r["mu"], r["controller"]),
                         []).append(r)
    lines = ["| scenario | join | sigma | mu | controller | seeds | falls | causes | onset "
             "landing outside the cone | foot slid in the onset stride | onset touch-down "
             "error, median abs | last landing outside the cone | slid within 0.3 s | "
             "landings outside the cone (all) | touch-down error rms | leg error, last 3 "
             "strides / before | pitch error, last 3 strides / before | landings at a rise "
             "ahead / drop ahead / drop behind / rise behind (all) | last landing at a "
             "rise ahead |",
             "|---" * 19 + "|"]
    for (sc, j, sg, mu, ctl), rs in cells.items():
        falls = [r for r in rs if r["fell"]]
        causes: dict[str, int] = {}
        for r in falls:
            causes[r["cause"]] = causes.get(r["cause"], 0) + 1
        ctext = ", ".join(f"{k} {v}" for k, v in sorted(causes.items(), key=lambda kv: -kv[1]))
        nf = len(falls)
        out_c = sum(1 for r in falls if r.get("last_outside_cone"))
        on_c = sum(1 for r in falls if r.get("onset_outside_cone"))
        on_s = sum(1 for r in falls if r.get("onset_slid"))
        on_e = _nanmed([abs(r.get("onset_td_err_ms", math.nan)) for r in falls])
        slid = sum(1 for r in falls if r.get("slid"))
        allpct = np.nanmean([r["landings_outside_cone_pct"] for r in rs])
        tde = np.nanmedian([r["td_err_rms_ms"] for r in rs])
        dl_last = [max(r["dl_last_cm"]) for r in falls if r.get("dl_last_cm")]
        dl_bef = [r["dl_before_median_cm"] for r in falls]
        dp_last = [max(r["dphi_last_deg"]) for r in falls if r.get("dphi_last_deg")]
        dp_bef = [r["dphi_before_median_deg"] for r in falls]
        pl = [r["landing_places_pct"] for r in rs if r.get("landing_places_pct")]
        pl_text = " / ".join(_f(float(np.mean([d[k] for d in pl]))) for k in PLACES[:4]) \
            + " %" if pl else "-"  # (records from before the landing places: none)
        at_rise = (f"{sum(1 for r in falls if r.get('last_place') == 'rise ahead')} of {nf}"
                   if all("last_place" in r for r in falls) else "-")
        lines.append(
            f"| {sc} | {j} | {sg:g} cm | {'pinned' if mu is None else f'{mu:g}'} | {ctl} | "
            f"{len(rs)} | {nf} | {ctext or '-'} | {on_c} of {nf} | {on_s} of {nf} | "
            f"{_f(on_e, '%.0f')} ms | {out_c} of {nf} | {slid} of {nf} | "
            f"{_f(float(allpct))} % | {_f(float(tde))} ms (median of runs) | "
            f"{_f(_nanmed(dl_last), '%.2f')} / {_f(_nanmed(dl_bef), '%.2f')} cm | "
            f"{_f(_nanmed(dp_last))} / {_f(_nanmed(dp_bef))} deg | {pl_text} | {at_rise} |")
    rows = ["| scenario | join | seed | fell at | cause | onset: s before the fall, landing "
            "slope, touch-down error, slid | slid (s before) | last landing slope (cone) | "
            "touch-down error, last 3 strides | leg error, last 3 strides (before) | pitch "
            "error, last 3 strides (before) | last landing place |",
            "|---" * 12 + "|"]
    for r in records:
        if not r["fell"]:
            continue
        rows.append(
            f"| {r['scenario']} | {r['join']} | {r['seed']} | {r['t_end_s']:.2f} s | "
            f"{r['cause']} | {_f(r.get('onset_before_s'), '%.2f')} s, "
            f"{_f(r.get('onset_slope_deg'))} deg, {_f(r.get('onset_td_err_ms'), '%+.0f')} ms, "
            f"{'slid' if r.get('onset_slid') else 'no slide'} | "
            f"{'yes' if r.get('slid') else 'no'} "
            f"({_f(r.get('slide_before_s'), '%.2f')}) | "
            f"{_f(r.get('last_slope_deg'))} deg ({r['cone_deg']:.0f}) | "
            f"{_lst(r.get('td_err_last_ms'), '%+.0f')} ms | "
            f"{_lst(r.get('dl_last_cm'), '%.2f')} ({_f(r.get('dl_before_median_cm'), '%.2f')})"
            f" cm | {_lst(r.get('dphi_last_deg'))} ({_f(r.get('dphi_before_median_deg'))}) "
            f"deg | {r.get('last_place', '-')} |")
    return "\n".join(lines) + "\n\nPer fall:\n\n" + "\n".join(rows) + "\n"


def _nanmed(vs) -> float:
    a = np.asarray([v for v in vs if v is not None], float)
    return float(np.nanmedian(a)) if a.size and np.any(np.isfinite(a)) else math.nan
