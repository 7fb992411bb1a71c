"""`monopod gait ...`: list, show, floquet (fast paths), and bad input rejected by name."""

from __future__ import annotations

import json

import pytest

from monopod.cli import main


def test_gait_list_prints_the_library(capsys):
    assert main(["gait", "list"]) == 0
    out = capsys.readouterr().out
    assert "J/stride" in out and "cm/s" in out
    assert "14.5" in out and "3.2" in out and "25.0" in out


def test_gait_show_writes_a_png(tmp_path, capsys):
    png = tmp_path / "g.png"
    assert main(["gait", "show", "--speed", "14.5", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "J/stride" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.png"]  # no temporary left


def test_gait_floquet_json(tmp_path, capsys):
    from monopod.gaits.library import library_dir

    js = tmp_path / "f.json"
    gait = library_dir() / "reference_v003.2cm_s.npz"
    assert main(["gait", "floquet", str(gait), "--json", str(js), "--no-refine"]) == 0
    out = capsys.readouterr().out
    assert "|lambda|" in out and "verdict" in out and "dominant direction" in out
    d = json.loads(js.read_text())
    assert len(d["eigenvalues"]) == 8 and d["spectral_radius"] > 0
    assert d["verdict"] in ("stable", "unstable") and d["coordinates"][4] == "x'"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["gait", "floquet", "--speed", "-5"], "--speed"),
        (["gait", "show", "--speed", "abc"], "--speed"),
        (["gait", "optimize", "--speed", "1e4"], "--speed"),
        (["gait", "floquet", "--speed", "14.5", "--step", "1"], "--step"),
        (["gait", "optimize", "--speed", "10", "--objective", "fast"], "--objective"),
    ],
)
def test_bad_values_are_rejected_by_name(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv + ["--json" if argv[1] == "floquet" else "--out", str(tmp_path / "x")])
    assert e.value.code == 2
    assert needle in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_speed_not_in_the_library(tmp_path, capsys):
    rc = main(["gait", "show", "--speed", "5", "--out", str(tmp_path / "g.png")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--speed" in err and "14.5" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_malformed_gait_file_is_one_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a gait")
    out = tmp_path / "f.json"
    rc = main(["gait", "floquet", str(bad), "--json", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "path" in err and "monopod-gait" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]


def test_wrong_output_suffix(tmp_path, capsys):
    rc = main(["gait", "show", "--speed", "14.5", "--out", str(tmp_path / "g.jpg")])
    assert rc == 2
    assert "--out" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
