"""What people read about gaits, recomputed from the files: the library's costs (its index,
the gait headers and the table of docs/results.md) from the raw samples, and the validators fed
deliberately broken gaits (each defect must show in its own residual, at its own size)."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from monopod import Monopod, RobotParams
from monopod.gaits import GaitFileError, load_gait, save_gait
from monopod.gaits.library import LIBRARY_SPEEDS_CM_S, library_dir, list_library
from monopod.gaits.validate import collocation_residuals, stride_costs

ROOT = Path(__file__).resolve().parents[1]
REF = RobotParams.reference()
E_J, T_S = REF.units.energy_J, REF.units.time_s


def _raw(path):
    """The file's arrays and header, read with numpy alone (not through the loader)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, json.loads(str(arrays["meta"][()]))


def _simpson(t, y):
    """Composite Simpson on nodes (even indices) and midpoints, written out."""
    h2 = t[2::2] - t[0:-1:2]  # interval lengths
    return float(np.sum(h2 / 6.0 * (y[0:-1:2] + 4.0 * y[1::2] + y[2::2])))


def _costs_from_samples(arrays, meta):
    """Energy bookkeeping of one stride from the raw samples (docs/model.md, docs/gaits.md)."""
    prm = RobotParams.from_dict(meta["params"])
    m = Monopod(prm)
    b = (2 * prm.damping_ratio_hip * math.sqrt(prm.k_alpha * prm.leg_inertia),
         2 * prm.damping_ratio_leg * math.sqrt(prm.k_l * prm.m3))
    out = dict(wpos=0.0, wneg=0.0, wnet=0.0, damp=0.0)
    for ph in ("flight", "stance"):
        t, tau, ud, qd = (arrays[f"{ph}.{c}"] for c in ("t", "tau", "ud", "qd"))
        for j in range(2):
            P = tau[:, j] * ud[:, j]
            out["wpos"] += _simpson(t, np.where(P > 0, P, 0.0))
            out["wneg"] += _simpson(t, np.where(P < 0, -P, 0.0))
            out["wnet"] += _simpson(t, P)
            out["damp"] += _simpson(t, b[j] * (ud[:, j] - qd[:, 3 + j]) ** 2)
    qf, vf = arrays["flight.q"][-1], arrays["flight.qd"][-1]
    qs, vs = arrays["stance.q"][0], arrays["stance.qd"][0]
    out["impact"] = 0.5 * vf @ m.mass_matrix(qf) @ vf - 0.5 * vs @ m.mass_matrix(qs) @ vs
    lam = arrays["stance.lam"]
    sel = lam[:, 1] > 1e-3 * lam[:, 1].max()
    out["friction"] = float(np.max(np.abs(lam[sel, 0]) / lam[sel, 1]))
    out["tau_peak"] = np.abs(np.vstack([arrays["flight.tau"], arrays["stance.tau"]])).max(0)
    out["distance"] = meta["speed"] * meta["period"]
    return out


@pytest.fixture(scope="module")
def library():
    out = {}
    for e in list_library():
        path = library_dir() / e["file"]
        arrays, meta = _raw(path)
        out[e["speed_cm_s"]] = dict(entry=e, arrays=arrays, meta=meta,
                                    gait=load_gait(path, REF),
                                    costs=_costs_from_samples(arrays, meta))
    assert sorted(out) == sorted(LIBRARY_SPEEDS_CM_S)
    return out


def test_library_costs_recomputed_from_the_samples(library):
    for v, g in library.items():
        c, sc, cost = g["costs"], stride_costs(g["gait"]), g["meta"]["cost"]
        # the power changes sign: |P| instead of max(0, P) would add W- (> 1 %, 1e7 x the
        # tolerance below)
        assert c["wneg"] > 0.01 * c["wpos"], v
        for key, mine in (("work_positive", c["wpos"]), ("work_net", c["wnet"]),
                          ("damper_dissipation", c["damp"]), ("impact_loss", c["impact"]),
                          ("friction_ratio_max", c["friction"])):
            assert sc[key] == pytest.approx(mine, rel=1e-12, abs=1e-15), (v, key)
            assert cost[key] == pytest.approx(mine, rel=1e-9, abs=1e-15), (v, key)
        np.testing.assert_allclose([sc["tau_peak_hip"], sc["tau_peak_leg"]], c["tau_peak"],
                                   rtol=1e-15)
        # periodic orbit: the motors' net work is what the dampers and the impact took
        assert c["wnet"] == pytest.approx(c["damp"] + c["impact"], abs=2e-4)
        assert sc["work_positive_J"] == pytest.approx(c["wpos"] * E_J, rel=1e-12)
        if v > 0:
            assert sc["cot"] == pytest.approx(c["wpos"] / c["distance"], rel=1e-12)
            assert g["gait"].cot == pytest.approx(c["wpos"] / c["distance"], rel=1e-9)
        else:
            assert sc["cot"] == math.inf


def test_library_index_matches_its_files(library):
    for v, g in library.items():
        e, meta, c = g["entry"], g["meta"], g["costs"]
        assert e["speed"] * REF.units.factor("speed_cm") == pytest.approx(v, abs=1e-9)
        assert e["speed"] == meta["speed"]
        assert e["period_s"] == pytest.approx(meta["period"] * T_S, rel=1e-12)
        assert e["flight_s"] == pytest.approx(meta["durations"]["flight"] * T_S, rel=1e-12)
        assert e["stance_s"] == pytest.approx(meta["durations"]["stance"] * T_S, rel=1e-12)
        assert e["work_positive_J"] == pytest.approx(c["wpos"] * E_J, rel=1e-9)
        if v > 0:
            assert e["cot"] == pytest.approx(c["wpos"] / c["distance"], rel=1e-9)
        else:
            assert e["cot"] is None
        res = collocation_residuals(g["gait"])
        worst = max(res["dynamics"], res["collocation"], res["impact"], res["periodicity"])
        assert worst < 1e-9 and e["max_collocation_residual"] < 1e-9, (v, res)


def test_the_results_library_table_is_what_the_files_say(library):
    text = (ROOT / "docs" / "results.md").read_text()
    text = text[text.index("## The gait library"):]
    text = text[:text.index("\n## ", 1)]
    rows = re.findall(r"^\| (\d+\.\d) \| (.+) \|$", text, re.M)
    table = {float(v): [c.strip() for c in rest.split("|")] for v, rest in rows}
    assert sorted(table) == sorted(LIBRARY_SPEEDS_CM_S), "the library table: one row each"
    for v, cells in table.items():
        g = library[v]
        meta, c = g["meta"], g["costs"]
        want = [meta["period"] * T_S, meta["durations"]["flight"] * T_S,
                meta["durations"]["stance"] * T_S, c["wpos"] * E_J,
                c["wpos"] / c["distance"] if v > 0 else None, c["impact"] * E_J,
                c["damp"] * E_J]
        for cell, w in zip(cells, want, strict=True):
            if w is None:
                assert cell == "-"
                continue
            digits = len(cell.split(".")[1])
            assert abs(float(cell) - w) <= 0.5 * 10.0**-digits + 1e-12, (v, cells, want)


# -- validators on broken gaits ---------------------------------------------------------------
@pytest.fixture(scope="module")
def gait(library):
    return library[14.5]["gait"]


def _broken(gait, phase, channel, index, delta=None, value=None, **gait_changes):
    """A copy of `gait` with one sample of one channel changed."""
    ph = gait.phases[phase]
    a = getattr(ph, channel).copy()
    a[index] = a[index] + delta if value is None else value
    phases = dict(gait.phases)
    phases[phase] = dataclasses.replace(ph, **{channel: a})
    return dataclasses.replace(gait, phases=phases, **gait_changes)


D = 1e-4  # the defect planted; every residual of the library gait is below 1e-9


@pytest.mark.parametrize(
    "phase, channel, index, key",
    [
        ("stance", "lam", (7, 0), "dynamics"),  # lambda is part of the dynamics residual
        ("stance", "lam", (7, 1), "dynamics"),
        ("flight", "qdd", (4, 2), "dynamics"),
        ("stance", "tau", (9, 1), "torque"),
        ("flight", "qd", (0, 2), "periodicity"),  # velocities are periodic too
        ("flight", "u", (0, 1), "periodicity"),  # and the motor states
        ("stance", "q", (-1, 3), "periodicity"),
        ("stance", "qd", (0, 4), "impact"),
        ("stance", "ud", (0, 0), "motor_velocity_continuity"),
        ("stance", "ud", (-1, 1), "motor_velocity_continuity"),
        ("stance", "q", (0, 2), "impact_positions"),
        ("stance", "u", (0, 0), "impact_positions"),
    ],
)
def test_each_planted_defect_shows_in_its_residual(gait, phase, channel, index, key):
    base = collocation_residuals(gait)
    assert base[key] < 1e-9
    res = collocation_residuals(_broken(gait, phase, channel, index, D))
    assert res[key] == pytest.approx(D, rel=1e-6), (key, res)


def test_collocation_defect_of_a_kinked_trajectory(gait):
    # a position sample off its Hermite-Simpson polynomial: the midpoint defect is D
    res = collocation_residuals(_broken(gait, "flight", "q", (5, 1), D))
    assert res["collocation"] == pytest.approx(D, rel=1e-6)


def test_periodicity_checks_the_advance_in_x(gait):
    res = collocation_residuals(dataclasses.replace(gait, speed=gait.speed + D))
    assert res["periodicity"] == pytest.approx(D * gait.period, rel=1e-6)


def test_touchdown_height_liftoff_force_and_foot_drift(gait):
    res = collocation_residuals(_broken(gait, "flight", "q", (-1, 1), D))
    assert res["touchdown_height"] == pytest.approx(D, rel=1e-4)  # the foot moves with the hip
    res = collocation_residuals(_broken(gait, "stance", "lam", (-1, 1), value=D))
    assert res["liftoff_normal_force"] == pytest.approx(D, rel=1e-9)
    base = collocation_residuals(gait)["stance_foot_drift"]
    res = collocation_residuals(_broken(gait, "stance", "q", (12, 0), 1e-3))
    assert res["stance_foot_drift"] == pytest.approx(1e-3, abs=2 * base + 1e-12)


# -- the loader rejects inconsistent files ----------------------------------------------------
def _forge(tmp_path, gait, edit_meta=None, replace=None):
    src = save_gait(gait, tmp_path / "ok.npz")
    arrays, meta = _raw(src)
    if edit_meta:
        edit_meta(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    arrays.update(replace or {})
    dst = tmp_path / "bad.npz"
    np.savez(dst, **arrays)
    return dst


@pytest.mark.parametrize(
    "what, field",
    [
        ("period", "period"),
        ("duration", "durations.stance"),
        ("speed", "speed"),
        ("t_apex", "info.t_apex"),
        ("uneven", "flight.t"),
        ("float32", "stance.tau"),
        ("even", "stance.q"),
        ("cost", "cost.work_positive"),
    ],
)
def test_loader_rejects_inconsistent_files_naming_the_field(tmp_path, gait, what, field):
    f, s = gait.phases["flight"], gait.phases["stance"]
    edits = {
        "period": dict(edit_meta=lambda m: m.update(period=m["period"] * 1.001)),
        "duration": dict(edit_meta=lambda m: m["durations"].update(stance=-0.1)),
        "speed": dict(edit_meta=lambda m: m.update(speed=-0.01)),
        "t_apex": dict(edit_meta=lambda m: m["info"].update(
            t_apex=m["durations"]["flight"] * 1.01)),
        "uneven": dict(replace={"flight.t": f.t + 1e-4 * np.sin(np.arange(f.t.size)) *
                                (np.arange(f.t.size) % (f.t.size - 1) != 0)}),
        "float32": dict(replace={"stance.tau": s.tau.astype(np.float32)}),
        "even": dict(replace={"stance.q": s.q[:-1]}),
        "cost": dict(edit_meta=lambda m: m["cost"].pop("work_positive")),
    }
    with pytest.raises(GaitFileError) as e:
        load_gait(_forge(tmp_path, gait, **edits[what]))
    assert e.value.field == field, str(e.value)
