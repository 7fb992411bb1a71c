"""One terrain specification in SI: declared once, validated once, used by the Python API,
every subcommand that takes a terrain, the sweep space, the environment and the metadata;
options that do not apply to a terrain are refused with one line naming them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from monopod import RobotParams, terrain
from monopod.cli import main
from monopod.errors import ParameterError
from monopod.terrain_spec import KINDS, OPTIONS, TerrainSpec

U = RobotParams.reference().units
CM = U.factor("length_cm")


# -- the Python API ------------------------------------------------------------------------
def test_a_spec_fills_the_defaults_that_apply_and_builds_the_terrain():
    s = TerrainSpec("rough", sigma_cm=4.06)
    assert (s.spacing_cm, s.seed, s.join, s.riser_mm, s.slope_deg) == (2.9, 0, "linear",
                                                                        None, None)
    t = s.build()
    assert isinstance(t, terrain.Rough) and t.join == "linear"
    assert t.sigma == pytest.approx(4.06 / CM) and t.spacing == pytest.approx(2.9 / CM)
    st = TerrainSpec("rough-slope", slope_deg=-5, sigma_cm=2.32, seed=7, join="steps",
                     riser_mm=0.5)
    b = st.build()
    rough = next(p for p in b.parts if isinstance(p, terrain.Rough))
    assert rough.join == "steps" and rough.riser == pytest.approx(0.05 / CM)
    assert rough.seed == 7
    # read back into SI from the terrain and from its dict: the same spec
    assert TerrainSpec.of(b, U) == st and TerrainSpec.of(b.to_dict(), U) == st
    assert TerrainSpec.of(terrain.Flat(), U) == TerrainSpec("flat")
    assert st.describe() == ("slope -5 deg + rough ground, sigma 2.32 cm every 2.9 cm, seed "
                             "7, steps with 0.5 mm risers")
    assert st.describe(short=True) == "slope -5 deg + rough sigma 2.32 cm, seed 7, steps 0.5 mm"


@pytest.mark.parametrize("kw, field, needle", [
    ({"kind": "lava"}, "kind", "must be one of"),
    ({"kind": "flat", "sigma_cm": 1.0}, "sigma_cm", "has no effect on kind 'flat'"),
    ({"kind": "flat", "join": "steps"}, "join", "has no effect"),
    ({"kind": "slope", "slope_deg": 5, "seed": 3}, "seed", "has no effect on kind 'slope'"),
    ({"kind": "slope"}, "slope_deg", "is required"),
    ({"kind": "rough-slope", "sigma_cm": 1}, "slope_deg", "is required"),
    ({"kind": "rough"}, "sigma_cm", "is required"),
    ({"kind": "rough", "sigma_cm": 1, "slope_deg": 2}, "slope_deg", "has no effect"),
    ({"kind": "rough", "sigma_cm": 1, "riser_mm": 2}, "riser_mm", "without join steps"),
    ({"kind": "rough", "sigma_cm": 1, "join": "stairs"}, "join", "['linear', 'steps']"),
    ({"kind": "rough", "sigma_cm": 1, "join": "steps", "riser_mm": 0.05}, "riser_mm",
     "[0.1, 10] mm"),
    ({"kind": "rough", "sigma_cm": 1, "join": "steps", "riser_mm": 11}, "riser_mm", "10] mm"),
    ({"kind": "rough", "sigma_cm": 1, "join": "steps", "riser_mm": 6, "spacing_cm": 1},
     "riser_mm", "half of spacing_cm (5 mm here)"),
    ({"kind": "rough", "sigma_cm": 15}, "sigma_cm", "[0, 14.5] cm"),
    ({"kind": "rough", "sigma_cm": 1, "seed": 2**53}, "seed", "integer in [0, "),
    ({"kind": "rough", "sigma_cm": 1, "seed": 1.5}, "seed", "integer"),
    ({"kind": "slope", "slope_deg": float("nan")}, "slope_deg", "[-60, 60] deg"),
])
def test_bad_specs_are_one_error_naming_the_field(kw, field, needle):
    with pytest.raises(ParameterError) as e:
        TerrainSpec(**kw)
    assert e.value.field == field and needle in str(e.value), str(e.value)
    assert "\n" not in str(e.value)


def test_the_default_join_gives_the_same_ground_as_before():
    # linear is the default and builds exactly the profile of a Rough without a join
    a = TerrainSpec("rough", sigma_cm=1.0, seed=4).build()
    b = terrain.Rough(sigma=1.0 / CM, spacing=2.9 / CM, seed=4)
    np.testing.assert_array_equal(a.xs, b.xs)
    np.testing.assert_array_equal(a.zs, b.zs)


# -- the command line ----------------------------------------------------------------------
def test_every_subcommand_that_takes_a_terrain_declares_the_same_options():
    import argparse

    from monopod.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for cmd in ("simulate", "scenario"):
        acts = {a.dest: a for a in sub.choices[cmd]._actions}
        assert list(acts["terrain"].choices) == list(KINDS)
        for name, o in OPTIONS.items():
            assert o.flag in acts[name].option_strings and acts[name].default is None
            if o.type == "choice":
                assert list(acts[name].choices) == list(o.choices)


@pytest.mark.parametrize("argv, needle", [
    (["--sigma-cm", "1"], "--sigma-cm has no effect on --terrain flat"),
    (["--terrain", "slope"], "--slope-deg is required with --terrain slope"),
    (["--terrain", "slope", "--slope-deg", "5", "--seed", "3"], "--seed has no effect"),
    (["--join", "steps"], "--join has no effect on --terrain flat"),
    (["--terrain", "slope", "--slope-deg", "5", "--join", "steps"], "--join has no effect"),
    (["--terrain", "rough", "--sigma-cm", "1", "--riser-mm", "2"],
     "--riser-mm has no effect without --join steps"),
    (["--terrain", "rough", "--sigma-cm", "1", "--join", "steps", "--riser-mm", "20"],
     "--riser-mm"),
    (["--terrain", "rough", "--sigma-cm", "1", "--join", "stairs"], "--join"),
    (["--terrain", "rough", "--sigma-cm", "1", "--join", "steps", "--riser-mm", "8",
      "--spacing-cm", "1"], "--riser-mm"),
])
@pytest.mark.parametrize("cmd", [["simulate", "--no-plot"], ["scenario", "5", "--no-plot"]])
def test_options_a_terrain_does_not_take_are_refused_before_any_work(cmd, argv, needle,
                                                                       tmp_path, capsys):
    out = tmp_path / "x"
    rc = None
    try:
        rc = main([*cmd, *argv, "--duration", "0.1", "--out", str(out)])
    except SystemExit as e:  # argparse's own range and choice errors
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and "Traceback" not in err, err
    assert len([ln for ln in err.splitlines() if ln.strip()]) <= 2, err
    assert not out.exists()


def test_scenario_runs_on_the_steps_it_names_and_records_them(tmp_path):
    out = tmp_path / "s"
    assert main(["scenario", "5", "--terrain", "rough", "--sigma-cm", "1", "--join", "steps",
                 "--riser-mm", "2", "--seed", "3", "--duration", "0.3", "--no-plot",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["terrain"] == "rough sigma 1 cm, seed 3, steps 2 mm"
    t = s["run"]["terrain"]
    assert (t["kind"], t["join"], t["seed"]) == ("rough", "steps", 3)
    assert t["riser_mm"] == pytest.approx(2.0) and t["sigma_cm"] == pytest.approx(1.0)


# -- the sweep space -----------------------------------------------------------------------
def test_the_sweep_takes_its_terrain_fields_from_the_spec():
    from monopod.experiments.space import FIELDS

    for name, o in OPTIONS.items():
        f = FIELDS[name]
        assert (f.lo, f.hi, f.lo_open) == (o.lo, o.hi, o.lo_open)
        assert f.choices == o.choices
    assert FIELDS["sigma_cm"].default == 0.0 and FIELDS["slope_deg"].default == 0.0
    assert FIELDS["join"].default == "linear" and FIELDS["riser_mm"].default == 1.0


def test_a_sweep_point_on_smooth_ground_is_one_run_and_its_terrain_is_the_spec():
    from monopod.experiments.runner import terrain_of
    from monopod.experiments.space import expand, validate_point

    pts = expand({"sigma_cm": [0.0, 1.0], "seed": [0, 1, 2], "join": ["linear", "steps"]})
    assert len(pts) == 1 + 3 * 2  # the smooth ground once, whatever its seed and join
    flat = [p for p in pts if p["sigma_cm"] == 0.0]
    assert flat[0]["seed"] == 0 and flat[0]["join"] == "linear"
    p = validate_point({"sigma_cm": 2.0, "join": "steps", "riser_mm": 0.5, "seed": 4})
    t = terrain_of(p)
    assert t.join == "steps" and t.riser == pytest.approx(0.05 / CM) and t.seed == 4
    assert validate_point({"sigma_cm": 2.0, "riser_mm": 0.5})["riser_mm"] == 1.0  # linear
    assert terrain_of(validate_point({"slope_deg": 3.0})).to_dict() == {"type": "slope",
                                                                       "deg": 3.0}


@pytest.mark.parametrize("grid, field", [
    ({"seed": [1, 2]}, "seed"),
    ({"join": ["steps"]}, "join"),
    ({"spacing_cm": [3.0]}, "spacing_cm"),
    ({"sigma_cm": [1.0], "riser_mm": [2.0]}, "riser_mm"),
    ({"sigma_cm": [1.0], "join": ["steps"], "riser_mm": [20.0]}, "riser_mm"),
    ({"sigma_cm": [1.0], "join": ["stairs"]}, "join"),
])
def test_a_sweep_option_that_applies_to_no_point_is_refused(grid, field):
    from monopod.experiments.space import expand

    with pytest.raises(ParameterError) as e:
        expand(grid)
    assert e.value.field == field


def test_the_sweep_command_refuses_them_before_the_cluster_starts(tmp_path, capsys):
    out = tmp_path / "sw"
    rc = main(["sweep", "--param", "join=steps", "--param", "scenario=5", "--duration", "1",
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "join" in err and "smooth ground" in err and "Traceback" not in err
    assert not out.exists()


# -- the environment -----------------------------------------------------------------------
def test_the_environment_builds_its_ground_from_the_spec():
    pytest.importorskip("gymnasium")
    from monopod.envs import HopperConfig

    cfg = HopperConfig(sigma_cm=2.0, join="steps", riser_mm=0.5, seed=3)
    assert cfg.terrain_spec(None) == TerrainSpec("rough", sigma_cm=2.0, join="steps",
                                                 riser_mm=0.5, seed=3)
    t = cfg.terrain(None)
    assert t.join == "steps" and t.seed == 3
    for kw, field in (({"join": "steps"}, "join"), ({"sigma_cm": 1.0, "riser_mm": 2.0},
                                                    "riser_mm"),
                      ({"spacing_cm": 3.0}, "spacing_cm"), ({"seed": 2}, "seed"),
                      ({"sigma_cm": 1.0, "join": "x"}, "join")):
        with pytest.raises(ParameterError) as e:
            HopperConfig(**kw)
        assert e.value.field == field
