"""Tuning the tuned controller's levers with CMA-ES, and the ablation of its levers.

`tune` searches the continuous levers of `control.tuned.TunedConfig` (`SPACE`: each with its
range, searched in [0, 1] coordinates) with CMA-ES (the `cma` package). Each candidate is
scored by the existing Dask sweep machinery (`sweep.Farm`, `runner.run_point`) on training
seeds only (`TRAIN_SEEDS`, 0-199): scenarios 4 and 5 on rough ground at friction mu = 1 on
each join asked for, scored by the mean fraction of the duration survived (a run that
hops the whole duration counts 1), and, as a second term, the energy per stride of scenario 5
on flat ground at 14.5 cm/s over the tracked gait's optimum:

    cost = -(mean survived fraction) + energy_weight * max(0, E / E_gait - 1)

Every finished run is a row on disk (OUT/runs, the sweep's store) and every generation's
candidates are written before they are evaluated (OUT/tune_state.json; the CMA state as
OUT/cma.pkl), so a killed tuning resumes where it stopped, re-running nothing recorded. The
best candidate so far is written as a tuned file (`tuned.save_tuned`) after every
generation: OUT/tuned.json, which `--controller tuned --tuned-file` (or
$MONOPOD_TUNED_FILE) loads.

`ablation` runs, on evaluation seeds (5000 and up: never seen by the tuning), the paper's
controller, each lever of a tuned file alone and all together: survival on rough ground per
join at mu = 1 and the energy per stride on flat ground.
"""

from __future__ import annotations

import json
import math
import pickle
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError

TRAIN_SEEDS = range(0, 200)
EVAL_SEED_MIN = 5000
FLAT_SPEED_CM_S = 14.5


@dataclass(frozen=True)
class Dim:
    name: str  # a TunedConfig field
    lo: float
    hi: float


SPACE = (
    Dim("stance_settle", 0.2, 1.0),
    Dim("flight_settle", 0.2, 1.0),
    Dim("thrust_n_per_cm", -5.0, 5.0),
    Dim("retract_deg_s", -100.0, 300.0),
    Dim("retract_late_deg_s", -100.0, 300.0),
    Dim("raibert_scale", 0.5, 2.0),
    Dim("tau_fraction", 0.15, 0.6),
    Dim("liftoff_hold_ms", 0.0, 60.0),
)
# the perceptive levers (`--perception`): the controller reads the terrain map
PERCEPTIVE_SPACE = (
    Dim("liftoff_clear_cm", 0.0, 2.0),
    Dim("foothold_margin_cm", 0.05, 1.5),
    Dim("foothold_reach_cm", 0.3, 3.0),
    Dim("foothold_slope_deg", 10.0, 50.0),
    Dim("foothold_rise_cm", 0.5, 10.0),
    Dim("swing_clear_cm", 0.0, 3.0),
    Dim("reach_cm", 0.0, 8.0),
    Dim("thrust_ahead_n_per_cm", 0.0, 8.0),
    Dim("thrust_ahead_from_cm", 0.0, 5.0),
)


def space_of(perception: bool) -> tuple[Dim, ...]:
    return SPACE + PERCEPTIVE_SPACE if perception else SPACE


def levers_from_x(x: Sequence[float], base, space: Sequence[Dim] = SPACE) -> Any:
    """The levers of a point x in [0, 1]^d (clipped) on top of `base`."""
    kw = {}
    for d, v in zip(space, x, strict=True):
        v = min(max(float(v), 0.0), 1.0)
        kw[d.name] = d.lo + v * (d.hi - d.lo)
    return base.replace(**kw)


def x_from_levers(levers, space: Sequence[Dim] = SPACE) -> list[float]:
    return [min(max((getattr(levers, d.name) - d.lo) / (d.hi - d.lo), 0.0), 1.0)
            for d in space]


def lever_point(levers) -> dict[str, Any]:
    """The sweep-point keys of a lever set (every lever explicit: no preset dependency)."""
    pt: dict[str, Any] = {"controller": "tuned"}
    for k, v in asdict(levers).items():
        pt["tuned." + k] = v
    return pt


def check_seeds(seeds: Sequence[int], *, train: bool, option: str = "--seeds") -> list[int]:
    seeds = list(seeds)
    if not seeds:
        raise ParameterError(option, seeds, "needs at least one seed")
    if train and any(not (TRAIN_SEEDS.start <= s < TRAIN_SEEDS.stop) for s in seeds):
        raise ParameterError(option, f"{min(seeds)}..{max(seeds)}",
                             f"training seeds must lie in {TRAIN_SEEDS.start}.."
                             f"{TRAIN_SEEDS.stop - 1}")
    if not train and any(s < EVAL_SEED_MIN for s in seeds):
        raise ParameterError(option, f"{min(seeds)}..{max(seeds)}",
                             f"evaluation seeds must be >= {EVAL_SEED_MIN} (never tuned on)")
    return seeds


def named_cells(scenarios: Sequence[int], joins: Sequence[str],
                sigma: dict[tuple[int, str], float]) -> list[tuple[int, str]]:
    """The (scenario, join) cells that `sigma` names, in the order runs and tables take
    them (a cell --sigma-cm does not name is not run)."""
    return [(sc, j) for sc in scenarios for j in joins if (sc, j) in sigma]


def rough_points(base: dict[str, Any], *, seeds: Sequence[int], joins: Sequence[str],
                 sigma: dict[tuple[int, str], float], duration_s: float,
                 mu: float | None = 1.0, scenarios: Sequence[int] = (4, 5)
                 ) -> list[dict[str, Any]]:
    pts = []
    for sc, j in named_cells(scenarios, joins, sigma):
        for s in seeds:
            pts.append(dict(base, scenario=sc, sigma_cm=sigma[(sc, j)], seed=s, join=j,
                            duration_s=duration_s, friction_mu=math.inf if mu is None else mu))
    return pts


def flat_point(base: dict[str, Any], duration_s: float, scenario: int = 5) -> dict[str, Any]:
    """Flat ground at the scenario's speed (5: 14.5 cm/s, 4: 3.2 cm/s), mu = 1."""
    return dict(base, scenario=scenario, duration_s=duration_s, friction_mu=1.0)


class Evaluator:
    """Runs sweep points through one `sweep.Farm` (one cluster for the whole study), each
    row recorded durably in OUT and answered from disk when asked again."""

    def __init__(self, out: Path, *, workers: int = 1, progress: bool | None = None,
                 desc: str = "runs") -> None:
        from .sweep import Farm

        self.out = Path(out)
        self.farm = Farm(self.out, workers=workers)
        self.progress = progress if progress is not None else sys.stderr.isatty()
        self.bar = None
        self.desc = desc

    def set_total(self, total: int, initial: int = 0) -> None:
        if not self.progress:
            return
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=total, initial=initial, desc=self.desc, unit="run",
                            file=sys.stderr, dynamic_ncols=True)
        else:
            self.bar.total = total
            self.bar.refresh()

    def run(self, points: list[dict[str, Any]]) -> list[dict[str, Any]]:
        from .space import run_id, validate_point

        pts = [validate_point(p) for p in points]
        ids = [run_id(p) for p in pts]
        store = self.farm.store
        done = store.done_ids()
        rows: dict[str, dict[str, Any]] = {r: store.read_row(r) for r in set(ids) & done}
        if self.bar is not None:
            self.bar.update(len(set(ids) & done))
        todo = {r: p for r, p in zip(ids, pts, strict=True) if r not in rows}
        for p in todo.values():
            self.farm.submit(p)
        while self.farm.pending:
            _, row, _, _ = self.farm.next_done()
            rows[row["run_id"]] = row
            if self.bar is not None:
                self.bar.update(1)
        return [rows[r] for r in ids]

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self.farm.close()


MIN_PROGRESS = 0.5  # survival, as `monopod reproduce` counts it: no fall for the whole run
# and on average at least half the desired speed (hopping in place on the flat start, or
# sliding back, is not crossing the ground)


def progress(row: dict[str, Any]) -> float:
    """The run's average speed over MIN_PROGRESS of its desired speed, clipped to [0, 1]."""
    v, vd = row.get("average_speed_cm_s"), row.get("desired_speed_cm_s")
    if vd is None or vd <= 0:
        return 1.0
    if v is None or not math.isfinite(v):
        return 0.0
    return min(max(v / (MIN_PROGRESS * vd), 0.0), 1.0)


def survives(row: dict[str, Any]) -> bool:
    """`searches.survived` with MIN_PROGRESS: no fall and at least half the desired speed."""
    from .searches import survived

    return survived(row, MIN_PROGRESS)


def survived_fraction(row: dict[str, Any]) -> float:
    """The tuning's smooth survival: 1 for a run that `survives`; else the fraction of the
    duration it lasted times its `progress`."""
    if row["status"] == "error" or row.get("end_time_s") is None:
        return 0.0
    if survives(row):
        return 1.0
    return float(row["end_time_s"]) / float(row["duration_s"]) * progress(row)


def energy_excess(row: dict[str, Any]) -> float:
    """Energy per stride over the tracked gait's optimum (NaN: the flat run fell or did not
    make half its desired speed)."""
    e, g = row.get("steady_energy_per_stride_J"), row.get("gait_energy_per_stride_J")
    if not survives(row) or e is None or g is None:
        return math.nan
    return float(e) / float(g) - 1.0


@dataclass(frozen=True)
class TuneSettings:
    generations: int = 10
    popsize: int = 8
    seeds: tuple[int, ...] = tuple(range(0, 20))
    duration_s: float = 30.0
    flat_duration_s: float = 30.0
    joins: tuple[str, ...] = ("linear",)
    sigma: tuple[tuple[int, str, float], ...] = ((4, "linear", 1.5), (5, "linear", 1.0))
    energy_weight: float = 1.0
    sigma0: float = 0.25
    cma_seed: int = 1
    workers: int = 1
    perception: bool = False  # also search PERCEPTIVE_SPACE
    scenarios: tuple[int, ...] = (4, 5)  # the scenarios searched (another keeps its start)

    def sigma_map(self) -> dict[tuple[int, str], float]:
        return {(sc, j): s for sc, j, s in self.sigma}

    def check(self) -> None:
        from ..errors import check_range

        if int(self.generations) != self.generations or not 1 <= self.generations <= 1000:
            raise ParameterError("generations", self.generations, "must be an integer in "
                                 "[1, 1000]")
        if int(self.popsize) != self.popsize or not 2 <= self.popsize <= 200:
            raise ParameterError("popsize", self.popsize, "must be an integer in [2, 200]")
        check_seeds(self.seeds, train=True)
        check_range("duration_s", self.duration_s, 0.0, 1e4, lo_open=True, unit="s")
        check_range("flat_duration_s", self.flat_duration_s, 0.0, 1e4, lo_open=True, unit="s")
        check_range("energy_weight", self.energy_weight, 0.0, 100.0)
        check_range("sigma0", self.sigma0, 0.0, 1.0, lo_open=True)
        if not self.scenarios or len(set(self.scenarios)) != len(self.scenarios) or any(
                sc not in (4, 5) for sc in self.scenarios):
            raise ParameterError("scenarios", list(self.scenarios), "must name 4, 5 or both, "
                                 "each once")
        sm = self.sigma_map()
        for sc in self.scenarios:
            for j in self.joins:
                if (sc, j) not in sm:
                    raise ParameterError("sigma", j, f"needs a sigma for scenario {sc} on the "
                                         f"{j} join")
        from .falls import rough_terrain

        for j in self.joins:
            rough_terrain(1.0, 0, j)


def _write_json(path: Path, data: Any) -> None:
    from ..io import atomic_write

    text = json.dumps(data, indent=1, default=float, allow_nan=True) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def tune(out: str | Path, settings: TuneSettings, *, start: dict[int, Any] | None = None,
         progress: bool | None = None, echo=None, command: str = "monopod tune"
         ) -> dict[str, Any]:
    """Run (or resume) the CMA-ES tuning into OUT: one search per scenario (4 and 5: their
    gaits differ threefold in speed, so each has its own levers), both evaluated in the
    same batches. Returns the state (each scenario's best candidate, its score, every
    generation's scores) and writes OUT/tuned.json after every generation.

    start: {scenario: TunedConfig} where each search starts (e.g. an earlier tuning's file;
    its levers outside `SPACE` are kept); default the paper's behaviour."""
    import cma

    from ..control.tuned import TUNED_SCENARIOS, TunedConfig, save_tuned

    say = echo or (lambda s: print(s, file=sys.stderr))
    settings.check()
    bases = {str(sc): (start or {}).get(sc, TunedConfig()) for sc in TUNED_SCENARIOS}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state_path, cma_path = out / "tune_state.json", out / "cma.pkl"
    settings_doc = json.loads(json.dumps(asdict(settings)))
    # (as stored: JSON turns the stance weights' tuple into a list)
    base_doc = json.loads(json.dumps({sc: asdict(b) for sc, b in bases.items()}))
    scs = [str(sc) for sc in TUNED_SCENARIOS if sc in settings.scenarios]
    space = space_of(settings.perception)
    state: dict[str, Any]
    if state_path.is_file():
        try:
            state = json.loads(state_path.read_text())
            with cma_path.open("rb") as f:
                es = pickle.load(f)
        except (json.JSONDecodeError, OSError, pickle.UnpicklingError, EOFError) as exc:
            raise ParameterError("--out", str(out), f"holds a damaged tuning state ({exc}); "
                                 "remove the folder or choose another") from None
        # the budget (generations) may grow and the workers change: neither moves a result
        free = ("generations", "workers")
        old_doc = {k: v for k, v in (state.get("settings") or {}).items() if k not in free}
        old_doc.setdefault("scenarios", [4, 5])  # (a tuning from before the option: both)
        if old_doc != {k: v for k, v in settings_doc.items() if k not in free} \
                or state.get("base") != base_doc:
            raise ParameterError("--out", str(out), "holds a tuning of other settings "
                                 f"({state.get('settings')}); repeat its command to resume "
                                 "it (a larger --generations extends it), or choose another "
                                 "folder")
        state["settings"] = settings_doc
        if state.get("space") != [asdict(d) for d in space]:
            raise ParameterError("--out", str(out), "holds a tuning of another lever space "
                                 f"({[d['name'] for d in state.get('space') or []]}); choose "
                                 "another folder")
        if len(state["generations"]) < settings.generations:
            say(f"monopod tune: resuming at generation {len(state['generations']) + 1} of "
                f"{settings.generations} in {out}")
    else:
        es = {sc: cma.CMAEvolutionStrategy(x_from_levers(bases[sc], space), settings.sigma0, {
            "bounds": [0.0, 1.0], "popsize": settings.popsize,
            "seed": settings.cma_seed + int(sc), "verbose": -9}) for sc in scs}
        state = {"format": "monopod-tune-state", "version": 1, "settings": settings_doc,
                 "base": base_doc, "space": [asdict(d) for d in space], "generations": [],
                 "pending": None, "best": {sc: None for sc in scs}, "wall_s": 0.0}
        with cma_path.open("wb") as f:
            pickle.dump(es, f)
        _write_json(state_path, state)
    sm = settings.sigma_map()
    n_rough = len(settings.joins) * len(settings.seeds)
    per_cand = n_rough + 1
    ev = Evaluator(out / "runs", workers=settings.workers, progress=progress, desc="tune")
    t0 = time.perf_counter()
    try:
        total = settings.generations * settings.popsize * per_cand * len(scs)
        ev.set_total(total, len(state["generations"]) * settings.popsize * per_cand * len(scs))
        while len(state["generations"]) < settings.generations:
            g = len(state["generations"])
            if state["pending"] is None:
                state["pending"] = {sc: [list(map(float, x)) for x in es[sc].ask()]
                                    for sc in scs}
                _write_json(state_path, state)
            pend = state["pending"]
            points = []
            for sc in scs:
                for x in pend[sc]:
                    lp = lever_point(levers_from_x(x, bases[sc], space))
                    points += rough_points(lp, seeds=settings.seeds, joins=settings.joins,
                                           sigma=sm, duration_s=settings.duration_s,
                                           scenarios=(int(sc),))
                    points.append(flat_point(lp, settings.flat_duration_s, int(sc)))
            rows = ev.run(points)
            gen: dict[str, Any] = {"generation": g + 1}
            k0 = 0
            for sc in scs:
                xs = pend[sc]
                scores, details = [], []
                for x in xs:
                    rr = rows[k0:k0 + per_cand]
                    k0 += per_cand
                    surv = float(np.mean([survived_fraction(r) for r in rr[:-1]]))
                    ex = energy_excess(rr[-1])
                    pen = settings.energy_weight * (max(0.0, ex) if math.isfinite(ex) else 1.0)
                    scores.append(-surv + pen)
                    details.append({"x": x, "levers": asdict(levers_from_x(x, bases[sc],
                                                                             space)),
                                    "cost": -surv + pen, "survived_fraction": surv,
                                    "survived_runs": sum(survives(r) for r in rr[:-1]),
                                    "rough_runs": len(rr) - 1, "flat_energy_vs_gait": ex})
                es[sc].tell([np.asarray(x) for x in xs], scores)
                kb = int(np.argmin(scores))
                if state["best"][sc] is None or scores[kb] < state["best"][sc]["cost"]:
                    state["best"][sc] = dict(details[kb], generation=g + 1)
                gen[sc] = {"candidates": details, "best_cost": scores[kb]}
            state["generations"].append(gen)
            state["pending"] = None
            state["wall_s"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            with cma_path.open("wb") as f:
                pickle.dump(es, f)
            _write_json(state_path, state)
            _save_best(out / "tuned.json", state, settings, settings_doc, cma.__version__,
                       save_tuned, TunedConfig, command, bases)
            say(f"monopod tune: generation {g + 1}/{settings.generations}: " + "; ".join(
                f"scenario {sc} best {state['best'][sc]['cost']:+.3f} (survived "
                f"{state['best'][sc]['survived_fraction']:.3f}, flat energy "
                f"{100 * state['best'][sc]['flat_energy_vs_gait']:+.1f} %)" for sc in scs))
    finally:
        ev.close()
    return state


def _save_best(path: Path, state, settings, settings_doc, cma_version, save_tuned, cfg_cls,
               command, bases):
    best = state["best"]
    levers = {int(sc): b for sc, b in bases.items()}  # a scenario not searched: its start
    levers.update({int(sc): cfg_cls(**b["levers"]) for sc, b in best.items()})
    kept = sorted(set(levers) - {int(sc) for sc in best})
    save_tuned(path, levers, provenance={
        "command": command, "optimizer": f"CMA-ES (cma {cma_version}), one search per "
        "scenario" + "".join(f"; scenario {sc} not searched: its start's levers"
                             for sc in kept),
        "generations_done": len(state["generations"]), "settings": settings_doc,
        "training_seeds": list(settings.seeds), "wall_s": state["wall_s"],
        "best": {sc: {k: b[k] for k in ("cost", "survived_fraction", "survived_runs",
                                          "rough_runs", "flat_energy_vs_gait", "generation")}
                 for sc, b in best.items()}})


# -- the ablation ---------------------------------------------------------------------------
def ablation_sets(tuned: dict[int, Any]) -> list[tuple[str, dict[int, Any] | None]]:
    """(name, {scenario: levers}) of the ablation: the paper's law, each lever that departs
    from it in either scenario alone, and all together."""
    from ..control.tuned import LEVERS, TunedConfig, lever_alone

    out: list[tuple[str, dict[int, Any] | None]] = [("paper (no lever)", None)]
    observer = any(v.estimator for v in tuned.values())
    for name in LEVERS:
        if name == "estimator" and not observer:
            continue  # its gains alone, the observer off, are the paper's law: added below
        alone = {sc: lever_alone(lev, name) for sc, lev in tuned.items()}
        if any(v != TunedConfig() for v in alone.values()):
            out.append((f"{name} alone", alone))
    out.append(("tuned (all levers)", dict(tuned)))
    if not observer:  # the observer, for noisy sensors
        out.insert(-1, ("estimator alone", {sc: TunedConfig(
            estimator=True, est_alpha=v.est_alpha, est_beta=v.est_beta)
            for sc, v in tuned.items()}))
        out.append(("tuned + estimator", {sc: v.replace(estimator=True)
                                          for sc, v in tuned.items()}))
    return out


NOISE_POS_CM, NOISE_ANGLE_DEG = 0.1, 0.5  # issue 17's sensor-noise target


def ablation(out: str | Path, tuned: dict[int, Any], *, seeds: Sequence[int],
             joins: Sequence[str], sigma: dict[tuple[int, str], float],
             duration_s: float = 150.0, flat_duration_s: float = 150.0, workers: int = 1,
             progress: bool | None = None, mu: float | None = 1.0,
             noise_seeds: Sequence[int] = (), ends_only: bool = False
             ) -> list[dict[str, Any]]:
    """One row per lever set: survivals per (scenario, join) at friction `mu` (None: the
    pinned foot), the flat-ground energy and, with `noise_seeds`, the share of flat-ground
    runs of scenario 5 that survive the sensor noise of the issue's target (0.1 cm on x, y,
    l and 0.5 deg on phi, alpha; the rates are the estimator's where it is on, else exact).
    ends_only: the paper's law, the tuned one and the tuned one with the estimator only."""
    seeds = check_seeds(seeds, train=False)
    if noise_seeds:
        noise_seeds = check_seeds(noise_seeds, train=False, option="noise_seeds")
    sets = ablation_sets(tuned)
    if ends_only:
        sets = [x for x in sets if x[0] in ("paper (no lever)", "tuned (all levers)",
                                            "tuned + estimator")]
    ev = Evaluator(Path(out) / "runs", workers=workers, progress=progress, desc="ablation")
    res = []
    try:
        plan = []
        for name, levs in sets:
            pts = []
            for sc in (4, 5):
                base = {} if levs is None else lever_point(levs[sc])
                pts += rough_points(base, seeds=seeds, joins=joins, sigma=sigma,
                                    duration_s=duration_s, scenarios=(sc,), mu=mu)
            base5 = {} if levs is None else lever_point(levs[5])
            for ns in noise_seeds:
                pts.append(dict(flat_point(base5, flat_duration_s, 5), noise_seed=ns,
                                noise_pos_cm=NOISE_POS_CM, noise_angle_deg=NOISE_ANGLE_DEG))
            for sc in (5, 4):
                base = {} if levs is None else lever_point(levs[sc])
                pts.append(flat_point(base, flat_duration_s, sc))
            plan.append((name, levs, pts))
        ev.set_total(sum(len(p) for _, _, p in plan))
        for name, levs, pts in plan:
            rows = ev.run(pts)
            cells = {}
            k = 0
            for sc, j in named_cells((4, 5), joins, sigma):
                rr = rows[k:k + len(seeds)]
                k += len(seeds)
                cells[f"{sc}/{j}"] = sum(survives(r) for r in rr)
            f5, f4 = rows[-2], rows[-1]
            noisy = rows[k:k + len(noise_seeds)]
            res.append({"name": name, "noise_ok": sum(survives(r) for r in noisy),
                        "n_noise": len(noise_seeds),
                        "rough_wall_s": [r.get("wall_s") for r in rows[:k]],
                        "levers": None if levs is None else {
                            str(sc): asdict(v) for sc, v in levs.items()},
                        "rough_ok": cells, "n_seeds": len(seeds),
                        "flat5_energy_J": f5.get("steady_energy_per_stride_J"),
                        "flat5_vs_gait": energy_excess(f5), "flat5_status": f5["status"],
                        "flat5_speed_cm_s": f5.get("steady_speed_cm_s"),
                        "flat4_energy_J": f4.get("steady_energy_per_stride_J"),
                        "flat4_speed_cm_s": f4.get("steady_speed_cm_s"),
                        "flat4_vs_gait": energy_excess(f4), "flat4_status": f4["status"],
                        "flat5_wall_s": f5.get("wall_s")})
    finally:
        ev.close()
    return res


def ablation_table(res: list[dict[str, Any]], joins: Sequence[str],
                   sigma: dict[tuple[int, str], float]) -> str:
    cols = named_cells((4, 5), joins, sigma)
    noise = bool(res and res[0].get("n_noise"))
    head = "| levers | " + " | ".join(
        f"scen. {sc}, {j}, sigma {sigma[(sc, j)]:g} cm" for sc, j in cols) + (
        " | scen. 5 flat, 14.5 cm/s | scen. 4 flat, 3.2 cm/s |") + (
        " scen. 5 flat, sensor noise 0.1 cm / 0.5 deg |" if noise else "")
    lines = [head, "|---" * (len(cols) + 3 + noise) + "|"]

    def en(e, x, st, v):
        if st != "ok" or e is None:
            return "fell" if st == "fell" else (st if st != "ok" else "-")
        speed = "" if v is None else f"{v:.2f} cm/s"
        if not math.isfinite(x):
            return f"{e:.3f} J ({speed}: under half the desired speed)"
        return f"{e:.3f} J ({100 * x:+.0f} %" + (f", {speed})" if speed else ")")

    for r in res:
        n = r["n_seeds"]
        lines.append(f"| {r['name']} | " + " | ".join(
            f"{r['rough_ok'][f'{sc}/{j}']} of {n}" for sc, j in cols) + " | "
            + en(r["flat5_energy_J"], r["flat5_vs_gait"], r["flat5_status"],
                 r["flat5_speed_cm_s"]) + " | "
            + en(r["flat4_energy_J"], r["flat4_vs_gait"], r["flat4_status"],
                 r.get("flat4_speed_cm_s")) + " |"
            + (f" {r['noise_ok']} of {r['n_noise']} |" if noise else ""))
    return "\n".join(lines) + "\n"
