"""`experiments.reproduce` writes the study folder the report reads (docs/file-formats.md,
"study directory"): every file, key, shape and unit of the contract, cells that agree with
the runs they come from, each run once in runs.parquet, and a second call that resumes from
the folder without running anything again. A small protocol (3 s runs, 2 seeds, two
scenarios, one friction) keeps it short; `monopod reproduce --quick` runs the same code."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from monopod.experiments.reproduce import PAPER, Settings, reproduce

SMALL = Settings(quick=True, duration_s=3.0, n_seeds=2, min_fraction=0.5, sigma_tol_cm=2.0,
                 slope_tol_deg=15.0, noise_tol=0.5, mismatch_tol=0.25, saturation_tol=0.25,
                 delay_max_ticks=16, mus=(1.0,), track_speeds=(14.5,), fig5_slopes=(0.0, 5.0),
                 fig5_speeds=(14.5,), fig5_mus=(1.0,), scenarios=(1, 5),
                 grid_scenarios=(5,), grid_mus=(1.0, math.inf), grid_seeds=2,
                 grid_min_fraction=0.5)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    s = reproduce(out, settings=SMALL, workers=2, progress=False, echo=lambda m: None,
                  report=False, command="test")
    return out, s


def test_study_json_and_runs_table(study):
    out, s = study
    j = json.loads((out / "study.json").read_text())
    assert j == json.loads(json.dumps(s))
    for k in ("format", "version", "kind", "title", "command", "created_utc", "wall_s", "quick",
              "package_version", "rules", "grid", "n_runs", "n_failed_runs"):
        assert k in j
    assert (j["format"], j["version"], j["kind"], j["quick"]) == ("monopod-study", 1,
                                                                  "reproduce", True)
    assert "QUICK" in j["rules"]["survival"] and "QUICK" in j["title"]
    assert j["wall_s"] > 0
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)) == j["n_runs"] > 20
    assert j["n_failed_runs"] == sum(r["status"] != "ok" for r in rows)
    assert j["n_errors"] == sum(r["status"] == "error" for r in rows)
    for col in ("scenario", "speed_cm_s", "slope_deg", "sigma_cm", "seed", "friction_mu",
                "noise_pos_cm", "delay_ticks", "mismatch_mass", "status", "failure_reason",
                "error", "end_time_s", "duration_s", "strides", "steady_speed_cm_s",
                "speed_std_cm_s", "energy_per_stride_J", "steady_energy_per_stride_J", "cot",
                "max_friction_ratio", "wall_s", "worker"):
        assert col in rows[0]
    assert {r["status"] for r in rows} <= {"ok", "fell", "error"}
    for r in rows:
        assert (r["status"] == "ok") == (r["end_time_s"] == pytest.approx(r["duration_s"]))


def test_table1_cells_are_the_runs(study):
    out, _ = study
    t = json.loads((out / "table1.json").read_text())
    rows = {r["run_id"]: r for r in pq.read_table(out / "runs.parquet").to_pylist()}
    assert t["scenarios"] == [1, 5]
    keys = [r["key"] for r in t["rows"]]
    assert keys == list(PAPER) and all(r["mu"] == 1.0 for r in t["rows"])
    cell = {r["key"]: r["cells"] for r in t["rows"]}
    for r in t["rows"]:
        assert set(r["cells"]) == {"1", "5"} and r["paper"] == PAPER[r["key"]]
        assert "quick" in r["label"] and all(c["text"] for c in r["cells"].values())
    knobs_off = {"slope_deg": 0.0, "sigma_cm": 0.0, "speed_cm_s": None, "noise_pos_cm": 0.0,
                 "noise_angle_deg": 0.0, "noise_vel_cm_s": 0.0, "noise_rate_deg_s": 0.0,
                 "delay_ticks": 0, "saturation": None, "mismatch_mass": 1.0,
                 "mismatch_inertia": 1.0, "friction_mu": 1.0}

    def plain(r, **but):  # the paper's controller (the rough grid's runs name theirs)
        if r.get("controller") not in (None, "paper"):
            return False
        return all(r[k] == v for k, v in {**knobs_off, **but}.items() if k not in but) and all(
            r[k] == v for k, v in but.items() if v is not ...)

    by_sc = {r["scenario"]: r for r in rows.values() if plain(r)}
    assert sorted(by_sc) == [1, 2, 3, 5]  # the table's and Fig. 3's
    assert cell["stability"]["1"]["value"] is False  # the open loop falls at 2.2 s
    assert cell["stability"]["5"]["value"] is (by_sc[5]["status"] == "ok")
    if by_sc[5]["status"] == "ok":
        assert cell["speed_reached"]["5"]["value"] == by_sc[5]["steady_speed_cm_s"]
        assert cell["energy_per_stride_J"]["5"]["value"] == by_sc[5][
            "steady_energy_per_stride_J"]
    assert cell["rough_sigma_cm"]["1"]["value"] is None
    assert cell["slope_range_deg"]["1"]["value"] is None
    lo, hi = cell["slope_range_deg"]["5"]["value"]
    assert -60 <= lo <= 0 <= hi <= 60
    # the slope ends: the runs at lo and hi survived
    slope_runs = {r["slope_deg"]: r["status"] for r in rows.values()
                  if r["scenario"] == 5 and plain(r, slope_deg=...)}
    assert slope_runs[lo] == "ok" and slope_runs[hi] == "ok"


def test_figure_data(study):
    out, _ = study
    f3 = np.load(out / "fig3.npz", allow_pickle=False)
    for sc in (1, 2, 3):
        t, q, qd = f3[f"s{sc}_t"], f3[f"s{sc}_q"], f3[f"s{sc}_q_des"]
        assert t.ndim == 1 and q.shape == qd.shape == (t.size, 5) and t.size > 100
        assert float(f3[f"s{sc}_end_s"]) == pytest.approx(t[-1], abs=2e-3)
        assert isinstance(str(f3[f"s{sc}_failure"]), str)
        # SI: the leg about 29 cm, the hip height tens of cm
        assert 20 < q[0, 4] < 40 and 20 < q[0, 1] < 60
    assert str(f3["s1_failure"])  # the open loop falls
    f4 = np.load(out / "fig4.npz", allow_pickle=False)
    for k in ("t", "q", "q_des", "stride_t_start", "stride_energy_J", "stride_cot",
              "gait_energy_J", "gait_cot", "speed_cm_s", "desired_speed_cm_s"):
        assert k in f4
    assert f4["q"].shape == f4["q_des"].shape == (f4["t"].size, 5)
    n = f4["stride_t_start"].size
    assert n >= 3 and np.all(f4["stride_t_start"] >= 0.5 * float(f4["end_s"]))  # 2nd half
    assert f4["stride_energy_J"].shape == f4["stride_speed_cm_s"].shape == (n,)
    assert f4["speed_cm_s"].shape == () and 10 < float(f4["speed_cm_s"]) < 20
    assert float(f4["gait_energy_J"]) == pytest.approx(0.555, abs=0.01)  # clear4cm 14.5
    assert float(f4["desired_speed_cm_s"]) == pytest.approx(14.5)
    f5 = pq.read_table(out / "fig5.parquet").to_pylist()
    assert len(f5) == 2 and {r["slope_deg"] for r in f5} == {0.0, 5.0}
    for r in f5:
        assert set(r) >= {"slope_deg", "desired_speed_cm_s", "steady_speed_cm_s",
                          "speed_std_cm_s", "fell", "friction_mu"}
    anim = out / "animation"
    assert (anim / "result.npz").is_file() and (anim / "summary.json").is_file()
    from monopod.simulator.result import SimulationResult

    res = SimulationResult.load(anim / "result.npz")
    assert res.end_time > 0


def test_robustness_thresholds(study):
    out, _ = study
    rob = json.loads((out / "robustness.json").read_text())
    knobs = [r["knob"] for r in rob]
    assert knobs == ["sensor_noise"] * 3 + ["delay_ticks", "mass_mismatch", "mass_mismatch",
                                            "saturation"]
    assert [r["side"] for r in rob[:3]] == ["all", "positions", "rates"]
    for r in rob:
        assert set(r) >= {"knob", "unit", "threshold", "rule"} and r["unit"] and r["rule"]
        assert r["threshold"] is None or math.isfinite(r["threshold"])
    d = next(r for r in rob if r["knob"] == "delay_ticks")
    assert d["threshold"] is None or d["threshold"] == int(d["threshold"])
    heavy, light = (r for r in rob if r["knob"] == "mass_mismatch")
    assert heavy["side"] == "heavier" and light["side"] == "lighter"
    assert heavy["threshold"] is None or heavy["threshold"] >= 1.0
    assert light["threshold"] is None or light["threshold"] <= 1.0


def test_a_second_call_resumes_without_running_again(study):
    out, s = study
    before = pq.read_table(out / "runs.parquet").to_pylist()
    s2 = reproduce(out, settings=SMALL, workers=1, progress=False, echo=lambda m: None,
                   report=False)
    after = pq.read_table(out / "runs.parquet").to_pylist()
    # only the figure runs (their arrays are not in the table) run again; same rows
    assert s2["runs_this_session"] == 0
    assert sorted(r["run_id"] for r in after) == sorted(r["run_id"] for r in before)
    assert json.loads((out / "table1.json").read_text())["rows"][0]["cells"]


def test_rough_grid_cells_are_the_runs(study):
    """rough_grid.json: one cell per controller, join and friction, each sigma the
    bisection's over evaluation seeds (5000 and up) with that controller and join, and the
    share of landings outside the cone the mean of those runs'."""
    out, _ = study
    grid = json.loads((out / "rough_grid.json").read_text())
    keys = {(c["scenario"], c["controller"], c["join"], c["friction_mu"]) for c in grid}
    assert keys == {(5, ctl, j, mu) for ctl in ("paper", "tuned", "learned")
                    for j in ("linear", "steps") for mu in (1.0, "inf")}
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    for c in grid:
        mu = math.inf if c["friction_mu"] == "inf" else c["friction_mu"]
        assert c["seeds"] == [5000, 5001]
        if not c["sigma_cm"]:
            continue
        at = [r for r in rows if r["scenario"] == 5 and r["sigma_cm"] == c["sigma_cm"]
              and r["seed"] >= 5000
              and r["friction_mu"] == mu and (r.get("join") or "linear") == c["join"]
              and (r.get("controller") or "paper") == c["controller"]]
        assert sorted(r["seed"] for r in at) == [5000, 5001]
        assert c["at"]["runs"] == 2
        assert c["at"]["survived"] == sum(r["status"] == "ok" for r in at)
        pct = [r["landings_outside_cone_pct"] for r in at]
        assert c["at"]["landings_outside_cone_pct"] == pytest.approx(float(np.mean(pct)))


def test_the_report_shows_the_rough_grid(study, tmp_path):
    """The report's grid table: one row per controller and join, a column per friction,
    each cell the grid's own words for that cell."""
    from monopod.experiments.tables import grid_cell_text
    from monopod.reporting.report import write_report

    out, _ = study
    page = write_report(out, tmp_path / "rep", gif=False).read_text()
    i = page.index('id="rough-grid"')
    table = page[i:page.index("</table>", i)]
    assert table.count("<tr>") == 1 + 3 * 2  # the header, 3 controllers x 2 joins
    assert "pinned foot" in table and "mu = 1" in table
    import html

    from monopod.control.tuned import tuned_source

    # which tuned file the tuned rows ran: recorded in the study and said above the table
    assert json.loads((out / "study.json").read_text())["tuned_file"] == tuned_source()
    assert f"the file {html.escape(tuned_source())}." in page[page.rindex("<p>", 0, i):i]
    from monopod.learning.policy import policy_source

    # and which policy the learned rows ran
    assert json.loads((out / "study.json").read_text())["policy_file"] == policy_source()
    assert f"The learned policy: the file {html.escape(policy_source())}." in page

    for c in json.loads((out / "rough_grid.json").read_text()):
        c["friction_mu"] = math.inf if c["friction_mu"] == "inf" else c["friction_mu"]
        assert html.escape(grid_cell_text(c)) in table
