"""Messages that say what went wrong, and options that are not silently ignored.

Issue 8, items 5 (a file of the wrong kind is named for what it is; argparse errors lead with
the message) and 6 (contradictory or incomplete option combinations are rejected).
"""

from __future__ import annotations

import numpy as np
import pytest

from monopod.cli import main
from monopod.errors import ParameterError
from monopod.gaits import load_gait
from monopod.gaits.library import library_dir
from monopod.io import describe_file
from monopod.simulator import SimulationResult

GAIT = library_dir() / "reference_v014.5cm_s.npz"


@pytest.fixture
def files(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("t, x\n0, 1\n")
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.zeros(3), b=np.ones(2))
    result = tmp_path / "run" / "result.npz"
    assert main(["simulate", "--duration", "0.2", "--controller", "passive", "--no-plot",
                 "--out", str(result.parent)]) == 0
    return {"text": text, "foreign": foreign, "result": result, "gait": GAIT}


def test_describe_file_names_what_a_file_is(files, tmp_path):
    assert describe_file(files["text"]) == "a text file"
    assert describe_file(files["foreign"]) == "a .npz archive"
    assert describe_file(tmp_path / "nope") == "missing"
    assert describe_file(tmp_path) == "a folder"
    (tmp_path / "b.bin").write_bytes(bytes(range(256)))
    assert describe_file(tmp_path / "b.bin") == "a binary file that is not a .npz archive"


@pytest.mark.parametrize("kind, needle", [
    ("text", "this file is a text file"),
    ("foreign", "no 'meta' entry; it holds a, b"),
    ("gait", "is a monopod gait file"),
])
def test_a_wrong_file_given_as_a_result_says_what_it_is(kind, needle, files):
    with pytest.raises(ParameterError) as e:
        SimulationResult.load(files[kind])
    msg = str(e.value)
    assert needle in msg and "monopod simulate" in msg
    assert "allow_pickle" not in msg and "('meta')" not in msg


@pytest.mark.parametrize("kind, needle", [
    ("text", "this file is a text file"),
    ("foreign", "no 'meta' entry; it holds a, b"),
    ("result", "is a monopod simulation result"),
])
def test_a_wrong_file_given_as_a_gait_says_what_it_is(kind, needle, files):
    with pytest.raises(ParameterError) as e:
        load_gait(files[kind])
    msg = str(e.value)
    assert needle in msg and "monopod-gait" in msg
    assert "allow_pickle" not in msg and "format_version = None" not in msg


def test_the_cli_passes_those_messages_on(files, capsys):
    assert main(["animate", str(files["text"])]) == 2
    assert "text file" in capsys.readouterr().err
    assert main(["gait", "show", str(files["result"]), "--out", str(files["text"].parent
                                                                     / "g.png")]) == 2
    err = capsys.readouterr().err
    assert "simulation result" in err and "not a gait" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, option", [
    (["simulate", "--sigma-cm", "-1"], "--sigma-cm"),
    (["simulate", "--terrain", "lava"], "--terrain"),
    (["gait", "floquet", "--speed", "-5"], "--speed"),
    (["simulate", "--no-such-option"], "--no-such-option"),
])
def test_argparse_errors_lead_with_the_message(argv, option, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("monopod ") and ": error: " in lines[0] and option in lines[0]
    assert len(lines) == 2 and "--help" in lines[1]  # no 13-line usage block
    assert not any(line.startswith("usage:") for line in lines)


# -- option combinations (item 6) -----------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["--terrain", "flat", "--slope-deg", "10"], "--slope-deg has no effect"),
    (["--terrain", "slope"], "--slope-deg is required"),
    (["--terrain", "rough"], "--sigma-cm is required"),
    (["--terrain", "rough-slope", "--sigma-cm", "1"], "--slope-deg is required"),
    (["--terrain", "slope", "--slope-deg", "5", "--seed", "3"], "--seed has no effect"),
    (["--terrain", "flat", "--sigma-cm", "1", "--spacing-cm", "3"],
     "--sigma-cm, --spacing-cm have no effect"),
    (["--terrain", "rough", "--sigma-cm", "1", "--slope-deg", "2"], "--slope-deg has no"),
    (["--controller", "raibert", "--gait-speed", "14.5"], "--gait-speed has no effect"),
    (["--controller", "passive", "--gait", "g.npz"], "--gait has no effect"),
    (["--controller", "gait", "--speed", "10"], "--speed has no effect"),
    (["--controller", "gait", "--height", "40", "--hip-deg", "2"], "--height, --hip-deg"),
    (["--controller", "gait", "--gait", "g.npz", "--gait-speed", "3.2"], "give one"),
    (["--controller", "gait", "--saturate"], "--saturate has no effect"),
    (["--no-plot", "--plot-end", "2"], "--plot-end has no effect"),
    (["--duration", "2", "--plot-start", "3"], "--plot-start"),
    (["--plot-start", "2", "--plot-end", "1"], "--plot-end"),
])
def test_contradictory_or_incomplete_options_are_rejected(argv, needle, tmp_path, capsys,
                                                          monkeypatch):
    import monopod.cli.simulate as cli_sim

    monkeypatch.setattr(cli_sim, "_warm_up", lambda *a: pytest.fail("work started"))
    out = tmp_path / "x"
    rc = main(["simulate", *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and "Traceback" not in err, err
    assert not out.exists()


def test_what_a_terrain_needs_is_used(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["simulate", "--terrain", "rough-slope", "--slope-deg", "-3", "--sigma-cm",
                 "0.5", "--seed", "7", "--duration", "0.2", "--no-plot", "--out",
                 str(out)]) == 0
    t = SimulationResult.load(out / "result.npz").terrain.to_dict()
    parts = {p["type"]: p for p in t["parts"]}
    assert parts["slope"]["deg"] == -3.0 and parts["rough"]["seed"] == 7
    assert parts["rough"]["sigma"] == pytest.approx(0.5 / 29.0)


def test_library_warnings_are_one_plain_line_before_the_run(tmp_path, capsys):
    assert main(["simulate", "--duration", "0.3", "--friction", "8", "--no-plot", "--out",
                 str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err.splitlines()
    warned = [line for line in err if "warning" in line]
    assert len(warned) == 1 and warned[0].startswith("monopod simulate: warning: friction mu")
    assert not any("UserWarning" in line for line in err)


def test_an_integer_field_takes_integers_in_range_and_names_itself():
    """`check_int` (every integer option of the environment, training and policy): an int
    or numpy integer in [lo, hi] comes back as int; a bool, a float, text, None or a number
    outside the range is one ParameterError naming the field and the range."""
    from monopod.errors import check_int

    got = check_int("num_envs", np.int64(3), 1, 5)
    assert got == 3 and type(got) is int
    assert check_int("num_envs", 1, 1, 5) == 1 and check_int("num_envs", 5, 1, 5) == 5
    for bad in (True, 2.0, "3", None, 0, 6):
        with pytest.raises(ParameterError) as e:
            check_int("num_envs", bad, 1, 5)
        assert e.value.field == "num_envs" and "must be an integer in [1, 5]" in str(e.value)
