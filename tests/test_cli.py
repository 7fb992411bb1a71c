"""The `monopod` command: outputs, SI units, and one clear error per bad input."""

import json

import pytest

from monopod.cli import main
from monopod.gaits.library import load_library_gait
from monopod.simulator import SimulationResult


def test_simulate_writes_result_summary_plot_and_animate_writes_gif(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--duration", "1.5", "--terrain", "rough", "--sigma-cm", "1",
               "--seed", "4", "--speed", "10", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "average speed" in text and "cm/s" in text
    assert sorted(p.name for p in out.iterdir()) == ["plot.png", "result.npz", "summary.json"]
    r = SimulationResult.load(out / "result.npz")
    s = json.loads((out / "summary.json").read_text())
    assert s["duration_s"] == pytest.approx(1.5, abs=1e-3)
    assert r.terrain.to_dict()["seed"] == 4
    assert r.terrain.to_dict()["sigma"] == pytest.approx(1.0 / 29.0)
    gif = tmp_path / "a.gif"
    assert main(["animate", str(out / "result.npz"), "--out", str(gif), "--end", "0.5",
                 "--fps", "10"]) == 0
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_set_overrides_a_parameter(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "0.2", "--set", "k_l=18", "--controller", "passive",
                 "--no-plot", "--out", str(out)]) == 0
    assert SimulationResult.load(out / "result.npz").params.k_l == 18.0


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--sigma-cm", "-1"], "--sigma-cm"),
        (["simulate", "--duration", "0"], "--duration"),
        (["simulate", "--terrain", "lava"], "--terrain"),
        (["simulate", "--seed", "x"], "--seed"),
        (["simulate", "--control-rate", "0"], "--control-rate"),
    ],
)
def test_bad_cli_values_are_rejected_by_name(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv + ["--out", str(tmp_path / "x")])
    assert e.value.code == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_bad_parameter_override_is_one_clear_error(tmp_path, capsys):
    rc = main(["simulate", "--set", "m1=-2", "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "m1" in err and "must be > 0" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_animate_rejects_a_file_that_is_not_a_result(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["animate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "must be a monopod-result .npz file" in err and "this file is" in err
    assert not (tmp_path / "bad.gif").exists()


def test_simulate_replays_a_library_gait_open_loop(tmp_path, capsys):
    out = tmp_path / "ol"
    assert main(["simulate", "--controller", "gait", "--gait-speed", "14.5", "--duration", "0.6",
                 "--no-plot", "--out", str(out)]) == 0
    r = SimulationResult.load(out / "result.npz")
    assert r.meta["controller"]["actuation"] == "motor"
    # the first stride (touch-down to touch-down) is the library gait's: its period to 1e-4 s
    # and its speed to 0.05 cm/s (measured: 5e-6 s and 0.003 cm/s at 1 kHz)
    g = load_library_gait(14.5)
    st = r.strides()
    assert st["duration"].size >= 1
    assert st["duration"][0] * r.params.units.time_s == pytest.approx(
        g.period * g.robot_params.units.time_s, abs=1e-4)
    assert st["speed"][0] * r.params.units.factor("speed_cm") == pytest.approx(g.speed_cm_s,
                                                                                abs=0.05)


def test_library_gaits_are_for_the_reference_robot(tmp_path, capsys):
    rc = main(["simulate", "--controller", "gait", "--params", "remy2011", "--out",
               str(tmp_path / "x")])
    assert rc == 2 and "--gait-speed" in capsys.readouterr().err
