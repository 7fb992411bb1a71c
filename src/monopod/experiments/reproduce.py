"""`monopod reproduce`: the paper's Table I, Figs. 3-5 and robustness beyond the paper,
every number measured by the simulator, into a study folder (docs/file-formats.md).

Table I, every cell at friction mu = 1 (the default rubber foot) and mu = 3 (near the
paper's no-slip contact), scenarios 1-5:

* stability: the scenario's preset run on flat ground lasts the full duration (150 s)
  without a fall;
* rough terrain: the largest sigma for which at least 90 % of 10 terrain seeds hop the
  full duration without a fall, by bisection (`bisection`) from smooth ground (safe) to
  `SIGMA_MAX_CM`, to `SIGMA_TOL_CM`;
* slope range: at each end the steepest slope hopped for the full duration (a slope is
  deterministic: one run per angle), by bisection from 0 deg to +-`SLOPE_MAX_DEG`;
* speed reached: the average speed over the second half of the stability run, with the
  std of its per-stride speeds;
* speed tracking: the scenario asked for each of `TRACK_SPEEDS_CM_S` (scenario 5: its
  desired speed; 1-4: the tracked library gait's speed) on flat ground reaches it within
  `TRACK_TOL` (steady speed over the second half, no fall);
* energy per stride: the stability run's positive motor work per stride over its second
  half, against the tracked gait's optimum.

Fig. 3: scenarios 1-3 (mu = 1) against their desired trajectories; Fig. 4: scenario 5's
steady state with per-stride energy and cost of transport against the optimal gait's;
Fig. 5: scenario 5 over slopes x desired speeds (the steady speed and its std over the
second half of each run, falls marked). Robustness of scenario 5 (flat, mu = 1): sensor
noise, control delay, model mismatch (heavier and lighter) and actuator saturation, each by
bisection like sigma (`ROBUSTNESS`).

Every run is a row of runs.parquet (the sweep format; `sweep.Farm`), so an interrupted
reproduction resumes from its folder without repeating a finished run. `--quick` is a smoke
version (short runs, 2 seeds, coarse tolerances), labelled so in study.json and the table.
At the end the report is drawn when `monopod.reporting.report` is installed.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

# the paper's Table I cells and the row labels: one source, with the report
from ..reporting.study import LABELS
from ..reporting.study import PAPER_TABLE1 as PAPER
from .bisection import Bisection, Rule
from .figures import figure_run, write_figures
from .searches import Driver, Search, survived
from .store import RUNS, Store, jsonable, write_json
from .tables import fmt, format_rough_grid, format_table, short_failure

SCENARIOS = (1, 2, 3, 4, 5)
MUS = (1.0, 3.0)
GRID_SCENARIOS = (4, 5)  # the rough-ground grid (Table I's rough rows, issue 17)
GRID_CONTROLLERS = ("paper", "tuned", "learned")  # learned: scenario 5 only
GRID_JOINS = ("linear", "steps")
GRID_MUS = (0.6, 1.0, 3.0, math.inf)  # inf: the pinned foot, the paper's contact
GRID_SEED0 = 5000  # evaluation seeds: the tuning draws from 0-199 (control.tuned)
SIGMA_MAX_CM = 8.0
NOISE_MAX = 2.0  # sensor noise scale s: cm and deg on positions, 10 s per s on rates
SLOPE_MAX_DEG = 60.0
TRACK_SPEEDS_CM_S = (9.0, 14.5, 20.0)
TRACK_TOL = 0.05
FIG5_SLOPES_DEG = (-10.0, -5.0, 0.0, 5.0, 10.0)
FIG5_SPEEDS_CM_S = (6.0, 9.0, 12.0, 14.5, 17.0, 20.0)
ANIMATION_SIGMA_CM = 1.0
ANIMATION_S = 10.0



@dataclass(frozen=True)
class Settings:
    """What a reproduction runs (full by default; `quick()` for the smoke version)."""

    quick: bool = False
    duration_s: float = 150.0
    n_seeds: int = 10
    min_fraction: float = 0.9
    min_progress: float = 0.5
    sigma_tol_cm: float = 0.1
    slope_tol_deg: float = 1.0
    noise_tol: float = 0.005
    mismatch_tol: float = 0.01
    saturation_tol: float = 0.02
    delay_max_ticks: int = 60
    mus: tuple[float, ...] = MUS
    track_speeds: tuple[float, ...] = TRACK_SPEEDS_CM_S
    fig5_slopes: tuple[float, ...] = FIG5_SLOPES_DEG
    fig5_speeds: tuple[float, ...] = FIG5_SPEEDS_CM_S
    fig5_mus: tuple[float, ...] = MUS
    scenarios: tuple[int, ...] = SCENARIOS
    robustness: bool = True
    # Table I's rough rows in full: each controller on each join at each friction, on
    # evaluation seeds the tuning never saw, at least grid_min_fraction of them surviving
    table1: bool = True  # Table I, Figs. 3-5 and the robustness thresholds
    rough_grid: bool = True
    grid_scenarios: tuple[int, ...] = GRID_SCENARIOS
    grid_controllers: tuple[str, ...] = GRID_CONTROLLERS
    grid_joins: tuple[str, ...] = GRID_JOINS
    grid_mus: tuple[float, ...] = GRID_MUS
    grid_seeds: int = 20
    grid_seed0: int = GRID_SEED0
    grid_min_fraction: float = 0.9

    @classmethod
    def quick_settings(cls) -> Settings:
        return cls(quick=True, duration_s=15.0, n_seeds=2, min_fraction=0.5, sigma_tol_cm=0.5,
                   grid_mus=(1.0,), grid_seeds=2, grid_min_fraction=0.5,
                   slope_tol_deg=4.0, noise_tol=0.1, mismatch_tol=0.05, saturation_tol=0.05,
                   delay_max_ticks=40, track_speeds=(9.0, 20.0), fig5_slopes=(-5.0, 0.0, 5.0),
                   fig5_speeds=(9.0, 14.5, 20.0), fig5_mus=(1.0,))

    @property
    def survive(self) -> str:
        return (f"the run hops {self.duration_s:g} s without a fall, on average at "
                f"{100 * self.min_progress:g} % of its desired speed or faster")

    def rule(self, seeds: int, fraction: float | None = None) -> Rule:
        f = self.min_fraction if fraction is None else fraction
        return Rule(f if seeds > 1 else 1.0, seeds, self.survive)


# -- the study ------------------------------------------------------------------------------
def _base(sc: int, mu: float, s: Settings, **kw) -> dict[str, Any]:
    return {"scenario": sc, "friction_mu": mu, "duration_s": s.duration_s, **kw}


class Reproduction:
    """The searches and runs of one reproduction and the tables built from them."""

    def __init__(self, s: Settings, driver: Driver) -> None:
        self.s = s
        self.d = driver
        self.stab: dict[tuple[int, float], dict[str, Any]] = {}
        self.track: dict[tuple[int, float], dict[float, dict[str, Any]]] = {}
        self.rough: dict[tuple[int, float], Search] = {}
        self.slope: dict[tuple[int, float, str], Search] = {}
        self.robust: dict[str, Search] = {}
        self.grid: dict[tuple[int, str, str, float], Search] = {}
        self.fig5: list[dict[str, Any]] = []

    # -- planning ---------------------------------------------------------------------------
    def plan(self) -> None:
        if self.s.table1:
            self._plan_table1()
        if self.s.rough_grid:
            self._plan_rough_grid()

    def _plan_table1(self) -> None:
        s = self.s
        n = s.n_seeds
        for mu in s.mus:
            for sc in s.scenarios:
                self.d.want(_base(sc, mu, s), lambda r, k=(sc, mu): self.stab.__setitem__(k, r))
                self.track[(sc, mu)] = {}
                for v in s.track_speeds if sc == 5 else ():  # 1-4 have no speed input
                    self.d.want(_base(sc, mu, s, speed_cm_s=v),
                                lambda r, k=(sc, mu), v=v: self.track[k].__setitem__(v, r))

                def rough_pts(x, sc=sc, mu=mu):
                    if x == 0.0:
                        return [_base(sc, mu, s)]
                    return [_base(sc, mu, s, sigma_cm=x, seed=k) for k in range(n)]

                b = Bisection(0.0, SIGMA_MAX_CM, s.sigma_tol_cm, s.rule(n), strict=False,
                              open_ends=True, safe_first=True,
                              name=f"sigma_cm (scenario {sc}, mu {mu:g})")
                self.rough[(sc, mu)] = Search(b.name, b, rough_pts, n)
                self.d.search(self.rough[(sc, mu)], lambda _s: None)
                for side, end in (("up", SLOPE_MAX_DEG), ("down", -SLOPE_MAX_DEG)):
                    b = Bisection(0.0, end, s.slope_tol_deg, s.rule(1), strict=False,
                                  open_ends=True, safe_first=True,
                                  name=f"slope_deg {side} (scenario {sc}, mu {mu:g})")
                    srch = Search(b.name, b, lambda x, sc=sc, mu=mu: [
                        _base(sc, mu, s, slope_deg=x)], 1)
                    self.slope[(sc, mu, side)] = srch
                    self.d.search(srch, lambda _s: None)
        for mu in s.fig5_mus:
            for sl in s.fig5_slopes:
                for v in s.fig5_speeds:
                    self.d.want(_base(5, mu, s, slope_deg=sl, speed_cm_s=v),
                                lambda r, sl=sl, v=v, mu=mu: self.fig5.append(
                                    {"slope_deg": sl, "desired_speed_cm_s": v,
                                     "friction_mu": mu, "row": r}))
        if s.robustness:
            self._plan_robustness()

    def _plan_rough_grid(self) -> None:
        s = self.s
        n = s.grid_seeds
        for sc in s.grid_scenarios:
            for ctl in s.grid_controllers:
                if ctl == "learned" and sc != 5:
                    continue  # the shipped policy acts on scenario 5
                for join in s.grid_joins:
                    for mu in s.grid_mus:
                        extra = {} if ctl == "paper" else {"controller": ctl}

                        def pts(x, sc=sc, mu=mu, join=join, extra=extra):
                            if x == 0.0:
                                return [_base(sc, mu, s, **extra)]
                            return [_base(sc, mu, s, sigma_cm=x, join=join,
                                          seed=s.grid_seed0 + k, **extra) for k in range(n)]

                        name = (f"sigma_cm (scenario {sc}, {ctl}, {join} join, "
                                f"mu {mu:g})")
                        b = Bisection(0.0, SIGMA_MAX_CM, s.sigma_tol_cm,
                                      s.rule(n, s.grid_min_fraction), strict=False,
                                      open_ends=True, safe_first=True, name=name)
                        self.grid[(sc, ctl, join, mu)] = Search(name, b, pts, n)
                        self.d.search(self.grid[(sc, ctl, join, mu)], lambda _s: None)

    def _plan_robustness(self) -> None:
        s = self.s
        n = s.n_seeds
        base = _base(5, 1.0, s)

        def noise_pts(x, pos=1.0, rate=10.0):
            if x == 0.0:
                return [dict(base)]
            return [dict(base, noise_pos_cm=pos * x, noise_angle_deg=pos * x,
                         noise_vel_cm_s=rate * x, noise_rate_deg_s=rate * x, noise_seed=k)
                    for k in range(n)]

        specs = [
            ("sensor_noise", Bisection(0.0, NOISE_MAX, s.noise_tol, s.rule(n), strict=False,
                                       open_ends=True, name="sensor noise"), noise_pts, n,
             "std s cm on x, y, l and s deg on phi, alpha; 10 s cm/s and 10 s deg/s on "
             "their rates"),
            ("sensor_noise_positions", Bisection(0.0, NOISE_MAX, s.noise_tol, s.rule(n),
                                                 strict=False, open_ends=True,
                                                 name="sensor noise on positions"),
             lambda x: noise_pts(x, 1.0, 0.0), n,
             "std s cm on x, y, l and s deg on phi, alpha; rates exact"),
            ("sensor_noise_rates", Bisection(0.0, 10 * NOISE_MAX, 10 * s.noise_tol,
                                             s.rule(n), strict=False, open_ends=True,
                                             name="sensor noise on rates"),
             lambda x: noise_pts(x, 0.0, 1.0), n,
             "std s cm/s on x', y', l' and s deg/s on phi', alpha'; positions exact"),
            ("delay_ticks", Bisection(0, s.delay_max_ticks, 1, s.rule(1), integer=True,
                                      strict=False, open_ends=True, name="delay"),
             lambda x: [dict(base, delay_ticks=int(x))], 1, "control ticks (1 ms)"),
            ("mass_mismatch", Bisection(1.0, 1.5, s.mismatch_tol, s.rule(1), strict=False,
                                        open_ends=True, name="model heavier"),
             lambda x: [dict(base, mismatch_mass=x, mismatch_inertia=x)], 1,
             "factor on the masses and inertias of the controller's model (heavier)"),
            ("mass_mismatch_light", Bisection(1.0, 0.5, s.mismatch_tol, s.rule(1),
                                              strict=False, open_ends=True,
                                              name="model lighter"),
             lambda x: [dict(base, mismatch_mass=x, mismatch_inertia=x)], 1,
             "factor on the masses and inertias of the controller's model (lighter)"),
            ("saturation", Bisection(1.0, 0.02, s.saturation_tol, s.rule(1), strict=False,
                                     open_ends=True, name="actuator limits"),
             lambda x: [dict(base, saturation=x)], 1,
             "fraction of the real actuator limits (7 N m hip, 242 N leg) the command is "
             "clipped at"),
        ]
        for key, b, pts, seeds, unit in specs:
            srch = Search(key, b, pts, seeds)
            srch.notes.append(unit)
            self.robust[key] = srch
            self.d.search(srch, lambda _s: None)

    def plan_figures(self, out: Path) -> None:
        """The runs of the figures: with their arrays unless the figure is on disk (then
        their rows only, from the store)."""
        s = self.s
        runs = [("fig3", f"fig3:{sc}", _base(sc, 1.0, s)) for sc in (1, 2, 3)]
        runs += [("fig4", "fig4", _base(5, 1.0, s)),
                 ("animation/result", "animation",
                  _base(5, 1.0, s, sigma_cm=ANIMATION_SIGMA_CM, seed=0,
                        duration_s=min(ANIMATION_S, s.duration_s)))]
        for name, tag, point in runs:
            if (out / f"{name}.npz").exists():
                self.d.want(point, lambda r: None)
            else:
                self.d.want(point, lambda r: None, task=figure_run, tag=tag)

    # -- tables -----------------------------------------------------------------------------
    def _fell_text(self, row: dict[str, Any]) -> str:
        if row["status"] == "error":
            return f"error: {row['error'].splitlines()[0]}"
        return f"falls at {row['end_time_s']:.2f} s ({short_failure(row)})"

    def table1(self) -> dict[str, Any]:
        s = self.s
        rows = []
        q = " (quick)" if s.quick else ""
        for mu in s.mus:
            cells: dict[str, dict[str, dict[str, Any]]] = {k: {} for k in PAPER}
            for sc in s.scenarios:
                k = str(sc)
                st = self.stab[(sc, mu)]
                ok = st["status"] == "ok"
                cells["stability"][k] = {
                    "value": ok, "text": (f"yes: {s.duration_s:g} s without a fall" if ok
                                          else f"no: {self._fell_text(st)}")}
                cells["rough_sigma_cm"][k] = self._threshold_cell(self.rough[(sc, mu)], "cm",
                                                                  2)
                up = self.slope[(sc, mu, "up")].bisection.result()
                dn = self.slope[(sc, mu, "down")].bisection.result()
                if up.value is None or dn.value is None:
                    cells["slope_range_deg"][k] = {"value": None,
                                                   "text": "none: falls on flat ground"}
                else:
                    lo_t = f"{dn.value:g}" + (" or steeper" if dn.censored else "")
                    hi_t = f"{up.value:+g}" + (" or steeper" if up.censored else "")
                    cells["slope_range_deg"][k] = {
                        "value": [dn.value, up.value],
                        "text": f"{lo_t} to {hi_t} deg"}
                if ok:
                    cells["speed_reached"][k] = {
                        "value": st["steady_speed_cm_s"],
                        "text": f"{fmt(st['steady_speed_cm_s'])} +- "
                                f"{fmt(st['speed_std_cm_s'])} cm/s (desired "
                                f"{fmt(st['desired_speed_cm_s'], 1)})"}
                    e, g = st["steady_energy_per_stride_J"], st["gait_energy_per_stride_J"]
                    rel = (f", {100 * (e / g - 1):+.0f} %" if e is not None and g else "")
                    cells["energy_per_stride_J"][k] = {
                        "value": e, "text": f"{fmt(e, 3)} J vs {fmt(g, 3)} J optimal{rel}"}
                else:
                    cells["speed_reached"][k] = {"value": None, "text": "- (falls)"}
                    cells["energy_per_stride_J"][k] = {"value": None, "text": "- (falls)"}
                cells["speed_tracking"][k] = self._tracking_cell(sc, mu)
            for key in PAPER:
                rows.append({"key": key, "label": LABELS[key] + q, "mu": mu,
                             "cells": cells[key], "paper": PAPER[key]})
        return {"scenarios": list(s.scenarios), "quick": s.quick, "rows": rows}

    def _threshold_cell(self, srch: Search, unit: str, nd: int) -> dict[str, Any]:
        r = srch.bisection.result()
        if r.censored == "safe end fails":
            return {"value": None, "text": "none: falls on smooth ground"}
        if r.censored == "unsafe end survives":
            return {"value": r.value, "text": f">= {r.value:g} {unit} (the whole range)"}
        return {"value": r.value, "text": f"{r.value:.{nd}f} {unit} (fails at "
                f"{r.failing:.{nd}f})"}

    def _tracking_cell(self, sc: int, mu: float) -> dict[str, Any]:
        if sc != 5:  # no desired-speed input: it hops at what its gait and laws give
            st = self.stab[(sc, mu)]
            if st["status"] != "ok":
                return {"value": False, "text": "no: no speed input (and it falls)"}
            # (its desired speed is the tracked gait's own)
            return {"value": False, "text": f"no: no speed input (hops at "
                    f"{fmt(st['steady_speed_cm_s'])} cm/s, its gait's "
                    f"{fmt(st['desired_speed_cm_s'], 1)})"}
        parts, good = [], True
        for v in self.s.track_speeds:
            r = self.track[(sc, mu)][v]
            if r["status"] != "ok" or r["steady_speed_cm_s"] is None:
                good = False
                parts.append(f"{v:g}: falls" if r["status"] == "fell" else f"{v:g}: error")
                continue
            e = r["steady_speed_cm_s"] / v - 1.0
            good &= abs(e) <= TRACK_TOL
            parts.append(f"{v:g} -> {r['steady_speed_cm_s']:.2f} ({100 * e:+.1f} %)")
        return {"value": good, "text": ("yes: " if good else "no: ") + ", ".join(parts)
                + " cm/s"}

    def rough_grid(self) -> list[dict[str, Any]]:
        """One cell per (scenario, controller, join, mu): the largest sigma survived and the
        ground's statistics there and where the bisection's bracket failed (the share of
        landings on faces steeper than the friction cone, the falls by cause)."""
        out = []
        for (sc, ctl, join, mu), srch in self.grid.items():
            r = srch.bisection.result()

            def stats(x, srch=srch):
                rows = srch.rows.get(x, []) if x is not None else []
                pct = [v for v in (rw.get("landings_outside_cone_pct") for rw in rows)
                       if v is not None and math.isfinite(v)]
                falls = Counter(short_failure(rw) for rw in rows if rw["status"] != "ok")
                return {"runs": len(rows),
                        "survived": sum(survived(rw, self.s.min_progress) for rw in rows),
                        "landings_outside_cone_pct": float(np.mean(pct)) if pct else None,
                        "falls": dict(falls)}

            out.append({"scenario": sc, "controller": ctl, "join": join, "friction_mu": mu,
                        "sigma_cm": r.value, "failing_sigma_cm": r.failing,
                        "censored": r.censored, "at": stats(r.value),
                        "at_failing": stats(r.failing), "quick": self.s.quick,
                        "seeds": [self.s.grid_seed0, self.s.grid_seed0 + self.s.grid_seeds
                                  - 1]})
        return out

    def robustness(self) -> list[dict[str, Any]]:
        out = []
        units = {"sensor_noise": "s (cm | deg; rates 10 s cm/s | deg/s), all coordinates",
                 "sensor_noise_positions": "s (cm | deg), positions only",
                 "sensor_noise_rates": "s (cm/s | deg/s), rates only",
                 "delay_ticks": "ticks (1 ms)",
                 "mass_mismatch": "factor on the model's masses and inertias (heavier)",
                 "mass_mismatch_light": "factor on the model's masses and inertias (lighter: "
                                        "the smallest survived)",
                 "saturation": "x real limits (the smallest fraction survived)"}
        censored = {None: "", "unsafe end survives": "; the whole range searched survives",
                    "safe end fails": "; even the safe end fails"}
        for key, srch in self.robust.items():
            r = srch.bisection.result()
            out.append({
                "knob": key.removesuffix("_light").removesuffix("_positions").removesuffix(
                    "_rates"),
                "side": {"mass_mismatch": "heavier", "mass_mismatch_light": "lighter",
                         "sensor_noise": "all", "sensor_noise_positions": "positions",
                         "sensor_noise_rates": "rates"}.get(key, ""),
                "unit": units[key], "threshold": r.value, "failing": r.failing,
                "censored": r.censored,
                "rule": r.rule + f"; bisection from {r.safe:g} towards {r.unsafe:g} to "
                        f"{r.tol:g}" + censored[r.censored],
                "meaning": srch.notes[0], "notes": srch.notes[1:],
                "evaluations": [{"x": e.x, "fraction": e.fraction} for e in r.evaluations],
                "scenario": 5, "terrain": "flat", "friction_mu": 1.0,
                "quick": self.s.quick})
        return out

    def fig5_table(self):
        import pyarrow as pa

        rows = sorted(self.fig5, key=lambda d: (d["friction_mu"], d["slope_deg"],
                                                d["desired_speed_cm_s"]))
        return pa.table({
            "slope_deg": [r["slope_deg"] for r in rows],
            "desired_speed_cm_s": [r["desired_speed_cm_s"] for r in rows],
            "steady_speed_cm_s": [r["row"]["steady_speed_cm_s"] for r in rows],
            "speed_std_cm_s": [r["row"]["speed_std_cm_s"] for r in rows],
            "fell": [r["row"]["status"] != "ok" for r in rows],
            "friction_mu": [r["friction_mu"] for r in rows],
            "run_id": [r["row"]["run_id"] for r in rows],
        })

    def rules(self) -> dict[str, str]:
        s = self.s
        q = "QUICK smoke version: short runs, few seeds, coarse tolerances; not the paper's " \
            "protocol. " if s.quick else ""
        return {
            "survival": q + f"a run survives when it hops {s.duration_s:g} s without a fall "
                        f"and its average speed is at least {100 * s.min_progress:g} % of "
                        "the desired speed (a robot trapped hopping in place is not "
                        "crossing the terrain); stability: the first part alone",
            "rough": f"largest sigma (heights N(0, sigma^2) every 2.9 cm) at which at least "
                     f"{100 * s.min_fraction:g} % of {s.n_seeds} terrain seeds survive; "
                     f"bisection from 0 to {SIGMA_MAX_CM:g} cm to {s.sigma_tol_cm:g} cm",
            "slope": f"at each end the steepest slope that survives (one run per angle: "
                     f"deterministic); bisection from 0 to +-{SLOPE_MAX_DEG:g} deg to "
                     f"{s.slope_tol_deg:g} deg",
            "speed_tracking": f"scenario 5 asked for each of {list(s.track_speeds)} cm/s "
                              f"reaches it within {100 * TRACK_TOL:g} % (average over the "
                              "second half, no fall; the tracked gait: the library's nearest "
                              "to the desired speed); scenarios 1-4 have no desired-speed "
                              "input (they hop at their gait's speed): no",
            "speed_reached": "average speed over the second half of the flat-ground run, "
                             "+- the std of its per-stride speeds",
            "energy": "positive motor work per stride over the second half of the "
                      "flat-ground run, against the tracked gait's optimum",
            "mu": f"every cell at friction mu = {', '.join(f'{m:g}' for m in s.mus)} "
                  "(1: the default rubber foot; 3: near the paper's no-slip contact)",
            "robustness": "scenario 5, flat ground, mu = 1; each knob by bisection like "
                          "sigma (sensor noise over the seeds of the noise)",
            "fig5": f"scenario 5 at slopes {list(s.fig5_slopes)} deg x desired speeds "
                    f"{list(s.fig5_speeds)} cm/s, mu {list(s.fig5_mus)}",
        }


def reproduce(out: str | Path, *, quick: bool = False, workers: int | None = None,
              scheduler: str | None = None, settings: Settings | None = None,
              command: str = "", progress: bool | None = None,
              echo: Callable[[str], None] | None = None, report: bool = True) -> dict[str, Any]:
    """Run the reproduction into `out`; returns study.json's content."""
    from .sweep import Farm, _bar, check_sweep_dir, write_study

    say = echo or (lambda m: print(m, file=sys.stderr))
    s = settings or (Settings.quick_settings() if quick else Settings())
    out = check_sweep_dir(out)
    t0 = time.perf_counter()
    store = Store(out)
    # any earlier reproduction in this folder is resumed: a run's row depends on its
    # parameters only (run_id), whatever the settings that asked for it
    manifest = store.open("reproduce", {}, asdict(s), "reproduce", None)
    manifest["fixed"] = jsonable(asdict(s))
    farm = Farm(out, workers=workers, scheduler=scheduler)
    drv = Driver(farm, say)
    drv.min_progress = s.min_progress
    try:
        parts = [p for p, on in (("Table I", s.table1), ("the rough grid", s.rough_grid))
                 if on]
        say(f"monopod reproduce{' --quick' if s.quick else ''}: {' and '.join(parts)}, runs "
            f"of {s.duration_s:g} s, {s.n_seeds} seeds (rough grid: {s.grid_seeds} "
            f"evaluation seeds from {s.grid_seed0}), friction mu = "
            f"{', '.join(f'{m:g}' for m in sorted(set(s.mus) | set(s.grid_mus)))}"
            + (f"; {len(drv.done_ids)} runs already recorded in {out}" if drv.done_ids
               else ""))
        drv.bar = _bar(0, 0, progress)
        rep = Reproduction(s, drv)
        if s.table1:
            rep.plan_figures(out)
        rep.plan()
        drv.run()
    except KeyboardInterrupt:
        say(f"monopod reproduce: interrupted; {len(store.done_ids())} runs are recorded in "
            f"{out / 'parts'}; run the same command again to resume")
        raise
    finally:
        if drv.bar is not None:
            drv.bar.close()
        farm.close()
    t1 = None
    if s.table1:
        import pyarrow.parquet as pq

        from ..io import atomic_write

        write_figures(out, drv.payloads)
        t1 = rep.table1()
        write_json(out / "table1.json", t1)
        write_json(out / "robustness.json", rep.robustness())
        f5 = rep.fig5_table()
        atomic_write(out / "fig5.parquet", lambda tmp: pq.write_table(f5, tmp))
    grid = rep.rough_grid()
    if s.rough_grid:
        write_json(out / "rough_grid.json", grid)
    wall = time.perf_counter() - t0
    store.close_session(manifest, wall, len(store.done_ids()))
    store.merge(order=drv.order, only=True)  # the runs of this study
    searches = (list(rep.rough.values()) + list(rep.slope.values())
                + list(rep.robust.values()) + list(rep.grid.values()))
    notes = drv.notes + [n for srch in searches for n in srch.notes] + [
        v for srch in searches for v in srch.bisection.violations]
    from ..control.tuned import tuned_source
    from ..learning.policy import policy_source

    study = write_study(
        out, kind="reproduce", title="Reproduction of Table I and Figs. 3-5"
        + (" (QUICK smoke version)" if s.quick else ""), command=command, grid={},
        fixed={}, manifest=manifest, quick=s.quick, rules=rep.rules(),
        extra={"settings": asdict(s), "runs_this_session": drv.n_runs, "notes": notes,
               # the tuned controller's file (its levers are in every run's row as well)
               "tuned_file": tuned_source(),
               # and the learned column's policy (its network's digest is in every run's id)
               **({"policy_file": policy_source()} if s.rough_grid
                  and "learned" in s.grid_controllers else {}),
               "searches": {srch.name: srch.bisection.result().to_dict()
                            for srch in searches}})
    if t1 is not None:
        say(format_table(t1))
    if grid:
        say(format_rough_grid(grid))
    say(f"monopod reproduce: {study['n_runs']} runs ({drv.n_runs} this session) in "
        f"{out / RUNS}; wall {study['wall_s']:.1f} s")
    if report:
        try:
            from ..reporting.report import write_report
        except ImportError:
            say("monopod reproduce: the report module is not installed "
                "(monopod.reporting.report); the study is complete without it")
        else:
            write_report(out)
            say(f"monopod reproduce: report in {out / 'report'}")
    return study
