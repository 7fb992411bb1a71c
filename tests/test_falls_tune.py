"""Why it falls (issue 17, item 2) and the CMA-ES tuning (item 3): the per-fall record reads
the run it came from, and a tuning of 2 generations writes a tuned file that loads."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from monopod.errors import ParameterError
from monopod.experiments.falls import analyse_run, fall_study, fall_tables, rough_terrain
from monopod.scenarios import run_scenario


@pytest.fixture(scope="module")
def fallen():
    ter = rough_terrain(2.32, 0, "linear")
    run = run_scenario(5, terrain=ter, duration_s=20.0, friction=1.0)
    assert run.result.failed, "scenario 5 on sigma 2.32 cm, seed 0, mu = 1 falls (README)"
    return run, ter


def test_a_fall_record_reads_its_run(fallen):
    run, ter = fallen
    rec = analyse_run(run, 1.0)
    res = run.result
    assert rec["fell"] and rec["t_end_s"] == pytest.approx(res.end_time * res.params.units.time_s)
    assert rec["cause"] in ("body low", "pitch", "leg short", "leg long",
                            "inconsistent contact")
    assert rec["cone_deg"] == pytest.approx(45.0)
    # the landing slope is the terrain's own at the contact point
    td = [e for e in res.events("touchdown")]
    last = [e for e in td if e["t"] <= res.end_time][-1]
    x = last["info"][0]
    if not np.any(np.isclose(ter.xs, x, atol=1e-12)):  # not at a vertex: one face
        assert rec["last_slope_deg"] == pytest.approx(math.degrees(math.atan(ter.slope(x))),
                                                      abs=1e-9)
    assert rec["last_outside_cone"] == (abs(rec["last_slope_deg"]) > 45.0)
    from monopod.experiments.falls import PLACES, landing_place

    assert rec["last_place"] == landing_place(ter, x, 29.0) and rec["last_place"] in PLACES
    assert len(rec["td_err_last_ms"]) == 3 and all(math.isfinite(v)
                                                    for v in rec["td_err_last_ms"])
    assert 0 <= rec["landings_outside_cone_pct"] <= 100
    assert all(v >= 0 for v in rec["dl_last_cm"] + rec["dphi_last_deg"])


def test_a_landing_is_placed_against_the_risers_around_it():
    """landing_place: on the steps join a contact point just before a riser up is at a rise
    ahead, just past one down behind it at a drop behind, mid-tread clear; the fall record
    counts every landing's place and names the last."""
    from monopod.experiments.falls import PLACES, landing_place

    ter = rough_terrain(2.32, 0, "steps")
    cm = 29.0  # the reference robot's l0 in cm: the map is in l0
    xs, zs = ter.xs, ter.zs
    k = next(i for i in range(2, xs.size - 2)
             if xs[i] - xs[i - 1] < 0.15 / cm and zs[i] - zs[i - 1] > 1.0 / cm)
    x_r = 0.5 * (xs[k - 1] + xs[k])  # a riser up at x_r
    assert landing_place(ter, x_r - 0.1 / cm, cm) == "rise ahead"
    assert landing_place(ter, x_r - 0.5 / cm, cm) == "clear"  # farther than NEAR_CM
    assert landing_place(ter, x_r + 0.1 / cm, cm) == "drop behind"  # on the upper tread
    run = run_scenario(5, terrain=ter, duration_s=3.0)
    rec = analyse_run(run, 1.0)
    assert set(rec["landing_places_pct"]) == set(PLACES)
    assert sum(rec["landing_places_pct"].values()) == pytest.approx(100.0)


def test_on_flat_ground_the_touchdown_error_is_small():
    from monopod.terrain import Flat

    run = run_scenario(5, terrain=Flat(), duration_s=4.0)
    rec = analyse_run(run, 1.0)
    assert not rec["fell"]
    assert rec["landings_outside_cone_pct"] == 0.0
    assert rec["landing_places_pct"]["clear"] == 100.0  # nothing rises or drops on flat
    assert rec["td_err_rms_ms"] < 10.0  # the closed loop keeps the gait's timing on flat


def test_the_fall_study_resumes_and_tabulates(tmp_path):
    recs = fall_study(tmp_path, scenarios=(5,), seeds=[0], duration_s=4.0, progress=False)
    lines = (tmp_path / "falls.jsonl").read_text().splitlines()
    again = fall_study(tmp_path, scenarios=(5,), seeds=[0], duration_s=4.0, progress=False)
    assert (tmp_path / "falls.jsonl").read_text().splitlines() == lines  # nothing re-run
    assert again == recs
    text = fall_tables(recs)
    assert "| 5 | linear | 2.32 cm | 1 | paper | 1 |" in text
    with pytest.raises(ParameterError, match="join"):
        fall_study(tmp_path, joins=("bumpy",))


def test_a_tuning_of_two_generations_writes_a_file_that_loads(tmp_path):
    pytest.importorskip("cma")
    from monopod.control.tuned import load_tuned
    from monopod.experiments.tune import TuneSettings, tune

    s = TuneSettings(generations=2, popsize=2, seeds=(0, 1, 2, 3), duration_s=5.0,
                     flat_duration_s=5.0)
    state = tune(tmp_path, s, progress=False)
    assert len(state["generations"]) == 2
    levers, doc = load_tuned(tmp_path / "tuned.json")
    assert doc["provenance"]["generations_done"] == 2
    assert doc["provenance"]["training_seeds"] == [0, 1, 2, 3]
    from monopod.control.tuned import TunedConfig

    assert levers == {int(sc): TunedConfig(**b["levers"]) for sc, b in state["best"].items()}
    # resuming a finished tuning re-runs nothing and changes nothing
    n_rows = len(list((tmp_path / "runs").rglob("*.parquet")))
    again = tune(tmp_path, s, progress=False)
    assert again["best"] == state["best"]
    assert len(list((tmp_path / "runs").rglob("*.parquet"))) == n_rows
    with pytest.raises(ParameterError, match="--out"):  # other settings: refused
        tune(tmp_path, TuneSettings(generations=2, popsize=2, seeds=(0, 1, 2, 3),
                                    duration_s=6.0, flat_duration_s=5.0), progress=False)
    # a larger budget extends it: the two generations stand, a third is added
    more = tune(tmp_path, TuneSettings(generations=3, popsize=2, seeds=(0, 1, 2, 3),
                                       duration_s=5.0, flat_duration_s=5.0), progress=False)
    assert json.dumps(more["generations"][:2]) == json.dumps(state["generations"])  # (NaN)
    assert len(more["generations"]) == 3
    assert load_tuned(tmp_path / "tuned.json")[1]["provenance"]["generations_done"] == 3
    with pytest.raises(ParameterError, match="training seeds"):
        TuneSettings(seeds=(5000,)).check()
    state_file = json.loads((tmp_path / "tune_state.json").read_text())
    assert state_file["settings"]["seeds"] == [0, 1, 2, 3]
    # a tuning made over another lever space (an older version's) is refused on resume,
    # not continued with its points read as other levers
    state_file["space"] = state_file["space"][:-1]
    (tmp_path / "tune_state.json").write_text(json.dumps(state_file))
    with pytest.raises(ParameterError, match="another lever space"):
        tune(tmp_path, s, progress=False)


@pytest.mark.parametrize("argv, needle", [
    (["scenario", "3", "--controller", "tuned", "--duration", "1"], "scenarios 4 and 5"),
    (["scenario", "5", "--tuned-file", "x.json", "--duration", "1"], "--controller tuned"),
    (["scenario", "5", "--controller", "tuned", "--tuned-file", "absent.json"],
     "--tuned-file"),
    (["falls", "--join", "bumpy"], "--join"),
    (["falls", "--tuned-file", "attitude"], "--controller tuned"),
    (["falls", "--controller", "tuned", "--tuned-file", "absent.json"], "--tuned-file"),
    (["tune", "--seeds", "5000..5003"], "training seeds"),
    (["tune", "--ablation", "absent.json"], "--ablation"),
    (["tune", "--ablation", "PKG", "--seeds", "0..3"], "evaluation seeds"),
])
def test_bad_input_is_one_line_naming_the_field_before_any_work(argv, needle, capsys,
                                                                 tmp_path, monkeypatch):
    from monopod.cli import main
    from monopod.control.tuned import packaged_tuned_path

    monkeypatch.chdir(tmp_path)
    argv = [str(packaged_tuned_path()) if a == "PKG" else a for a in argv]
    assert main(argv + (["--out", str(tmp_path / "o")] if argv[0] != "scenario" else
                        ["--out", str(tmp_path / "o"), "--no-plot"])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "o" / "runs").exists()


def test_an_ablation_runs_only_the_cells_its_sigmas_name(tmp_path):
    """--sigma-cm naming scenario 5's steps cell alone: the ablation runs that cell and the
    flat ground, and its table has that one rough column (no cell it was not given)."""
    from monopod.control.tuned import tuned_preset
    from monopod.experiments.tune import ablation, ablation_table

    levers = {sc: tuned_preset("attitude", sc) for sc in (4, 5)}
    sigma = {(5, "steps"): 1.0}
    res = ablation(tmp_path, levers, seeds=[5000], joins=["linear", "steps"], sigma=sigma,
                   duration_s=0.3, flat_duration_s=0.3, workers=1, progress=False,
                   ends_only=True)
    assert [sorted(r["rough_ok"]) for r in res] == [["5/steps"]] * len(res)
    table = ablation_table(res, ["linear", "steps"], sigma)
    assert "scen. 5, steps, sigma 1 cm" in table and "linear" not in table.splitlines()[0]


def test_a_fall_study_of_the_tuned_controller_keys_its_runs_by_the_levers(tmp_path):
    """Two tuned files in one study folder are two sets of runs (resuming with another file
    runs again), each with its own levers."""
    from monopod.control.tuned import tuned_preset

    kw = dict(scenarios=(5,), seeds=[0], duration_s=1.0, progress=False,
              controller="tuned", sigma_cm={5: 1.0}, joins=("steps",))
    a = fall_study(tmp_path, tuned={5: tuned_preset("reach", 5)}, **kw)
    b = fall_study(tmp_path, tuned={5: tuned_preset("attitude", 5)}, **kw)
    assert a[0]["key"] != b[0]["key"]
    lines = (tmp_path / "falls.jsonl").read_text().splitlines()
    assert len(lines) == 2
    again = fall_study(tmp_path, tuned={5: tuned_preset("reach", 5)}, **kw)
    assert again[0]["key"] == a[0]["key"]
    assert len((tmp_path / "falls.jsonl").read_text().splitlines()) == 2


def test_the_tune_step_option_sets_the_searchs_initial_step(tmp_path):
    import json

    from monopod.cli import main

    out = tmp_path / "t"
    assert main(["tune", "--out", str(out), "--generations", "1", "--popsize", "2",
                 "--seeds", "0..0", "--duration", "0.2", "--flat-duration", "0.2",
                 "--step", "0.05", "--no-progress"]) == 0
    state = json.loads((out / "tune_state.json").read_text())
    assert state["settings"]["sigma0"] == 0.05
    # the file says how it was made: the exact command
    prov = json.loads((out / "tuned.json").read_text())["provenance"]
    assert prov["command"].startswith("monopod tune ") and "--step 0.05" in prov["command"]


def test_a_tuning_started_at_stance_weights_resumes(tmp_path):
    """The start's levers are stored as JSON (the stance weights' tuple a list): resuming
    compares them as stored, not as the tuple (which refused every such resume)."""
    pytest.importorskip("cma")
    from monopod.control.tuned import TunedConfig
    from monopod.experiments.tune import TuneSettings, tune

    s = TuneSettings(generations=1, popsize=2, seeds=(0,), duration_s=0.3,
                     flat_duration_s=0.3)
    start = {4: TunedConfig(), 5: TunedConfig(stance_weights=(1.0, 1.0, 100.0))}
    first = tune(tmp_path, s, start=start, progress=False)
    again = tune(tmp_path, s, start=start, progress=False)
    assert json.dumps(again["best"]) == json.dumps(first["best"])


def test_a_tuning_of_one_scenario_runs_only_it_and_keeps_the_others_start(tmp_path):
    """--scenarios 5: only scenario 5's candidates are run; the file's scenario 4 is the
    start's levers, and its provenance says so."""
    pytest.importorskip("cma")
    import pyarrow.parquet as pq

    from monopod.control.tuned import TunedConfig, load_tuned
    from monopod.experiments.tune import TuneSettings, tune

    start4 = TunedConfig(stance_settle=0.3)
    s = TuneSettings(generations=1, popsize=2, seeds=(0, 1), duration_s=0.3,
                     flat_duration_s=0.3, scenarios=(5,),
                     sigma=((5, "linear", 1.0),))
    state = tune(tmp_path, s, start={4: start4}, progress=False)
    assert set(state["best"]) == {"5"}
    rows = [r for f in (tmp_path / "runs").rglob("*.parquet")
            for r in pq.read_table(f).to_pylist()]
    assert rows and {r["scenario"] for r in rows} == {5}
    levers, doc = load_tuned(tmp_path / "tuned.json")
    assert levers[4] == start4
    assert levers[5] == TunedConfig(**state["best"]["5"]["levers"])
    assert "scenario 4 not searched" in doc["provenance"]["optimizer"]
    with pytest.raises(ParameterError, match="scenario 5"):  # a searched cell needs a sigma
        TuneSettings(scenarios=(4, 5), sigma=((4, "linear", 1.0),)).check()
    with pytest.raises(ParameterError, match="scenarios"):
        TuneSettings(scenarios=(3,)).check()


def test_a_fall_study_of_a_learned_policy_runs_scenario_5_keyed_by_its_network(tmp_path):
    """controller "learned": the shipped policy's runs, keyed by its network's digest (a
    second policy in the same folder runs again); other scenarios, or a policy without the
    controller, are refused before any run."""
    from monopod.learning.policy import load_policy

    recs = fall_study(tmp_path, scenarios=(5,), seeds=[0], duration_s=2.0,
                      controller="learned", progress=False)
    digest = load_policy().meta["net_sha256"]
    assert recs[0]["controller"] == "learned" and digest in recs[0]["key"]
    assert set(recs[0]["landing_places_pct"]) and recs[0]["strides"] >= 1
    assert "| 5 | linear | 2.32 cm | 1 | learned | 1 |" in fall_tables(recs)
    for kw, field in (({"scenarios": (4, 5), "controller": "learned"}, "scenarios"),
                      ({"scenarios": (5,), "policy": "x.npz"}, "policy")):
        with pytest.raises(ParameterError) as e:
            fall_study(tmp_path / "no", seeds=[0], duration_s=2.0, progress=False, **kw)
        assert e.value.field == field
    assert not (tmp_path / "no").exists()
