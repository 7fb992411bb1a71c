"""Output places are checked before the work, and files get the usual permissions.

Issue 8, items 1 (a bad --out fails before the run, with one message naming the option, exit
2, nothing left on disk) and 4 (atomic writes keep 0666 minus the umask).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from monopod.cli import main
from monopod.io import atomic_write, check_output_dir, check_output_file, default_file_mode


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a command gets as far as simulating or solving."""

    def boom(*a, **k):
        raise AssertionError("the work started before the output place was checked")

    import monopod.cli.simulate as cli_sim
    import monopod.gaits.floquet as floquet
    import monopod.gaits.optimize as optimize
    import monopod.simulator as simulator

    monkeypatch.setattr(simulator, "simulate", boom)
    monkeypatch.setattr(cli_sim, "_warm_up", boom)
    monkeypatch.setattr(optimize, "optimize_gait", boom)
    monkeypatch.setattr(floquet, "gait_floquet", boom)


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _bad_places(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    return {
        "existing file": str(tmp_path / "afile"),
        "under a file": str(tmp_path / "afile" / "sub"),
        "virtual fs": "/proc/monopod-no-such/out",
        "unwritable": "/sys/monopod-test-out",
    }


@pytest.mark.parametrize("case", ["existing file", "under a file", "virtual fs", "unwritable"])
def test_simulate_rejects_a_bad_out_before_the_run(case, tmp_path, capsys, no_work):
    out = _bad_places(tmp_path)[case]
    before = _tree(tmp_path)
    rc = main(["simulate", "--duration", "5", "--out", out])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("monopod simulate: error: --out") and "Traceback" not in err
    assert err.count("\n") == 1  # one message
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("case, name", [
    ("existing folder", "adir"), ("under a file", "afile/x.gif"), ("wrong suffix", "x.png"),
    ("virtual fs", "/proc/monopod-no-such/a.gif"),
])
def test_animate_rejects_a_bad_out_before_rendering(case, name, tmp_path, capsys, monkeypatch):
    _bad_places(tmp_path)
    import monopod.simulator as simulator

    def no_load(*a, **k):
        raise AssertionError("the result was loaded before --out was checked")

    monkeypatch.setattr(simulator.SimulationResult, "load", no_load)
    before = _tree(tmp_path)
    out = name if name.startswith("/") else str(tmp_path / name)
    rc = main(["animate", str(tmp_path / "r.npz"), "--out", out])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and "Traceback" not in err
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("argv", [
    ["gait", "optimize", "--speed", "10", "--out", "{d}/afile/g.npz"],
    ["gait", "optimize", "--speed", "10", "--out", "/proc/monopod-no-such/g.npz"],
    ["gait", "floquet", "--speed", "14.5", "--json", "{d}/adir"],
    ["gait", "show", "--speed", "14.5", "--out", "/proc/monopod-no-such/g.png"],
    ["gait", "library", "--out", "{d}/afile"],
])
def test_gait_commands_check_their_outputs_first(argv, tmp_path, capsys, no_work):
    _bad_places(tmp_path)
    before = _tree(tmp_path)
    rc = main([a.replace("{d}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and ("--out" in err or "--json" in err) and "Traceback" not in err
    assert _tree(tmp_path) == before


def test_output_checks_create_nothing(tmp_path):
    target = tmp_path / "a" / "b" / "c"
    assert check_output_dir("--out", target, ("result.npz",)) == target
    assert check_output_file("--out", tmp_path / "x" / "f.gif", ".gif")
    assert list(tmp_path.iterdir()) == []  # no folder made, no probe left


def test_a_folder_in_place_of_a_planned_file_is_rejected(tmp_path):
    (tmp_path / "result.npz").mkdir()
    with pytest.raises(Exception, match="result.npz"):
        check_output_dir("--out", tmp_path, ("result.npz",))


# -- permissions ----------------------------------------------------------------------------
@pytest.fixture(params=[0o022, 0o027, 0o077])
def umask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


def test_atomic_write_gives_the_umask_mode_and_keeps_a_replaced_files_mode(umask, tmp_path):
    p = atomic_write(tmp_path / "f.txt", lambda tmp: Path(tmp).write_text("a"))
    assert _mode(p) == 0o666 & ~umask == default_file_mode()
    os.chmod(p, 0o600)
    atomic_write(p, lambda tmp: Path(tmp).write_text("b"))
    assert _mode(p) == 0o600 and p.read_text() == "b"
    assert [q.name for q in tmp_path.iterdir()] == ["f.txt"]  # no temporary left


def test_cli_files_get_the_usual_permissions(umask, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "0.3", "--controller", "passive", "--out",
                 str(out)]) == 0
    gif = tmp_path / "a.gif"
    assert main(["animate", str(out / "result.npz"), "--out", str(gif), "--fps", "5"]) == 0
    png = tmp_path / "g.png"
    assert main(["gait", "show", "--speed", "3.2", "--out", str(png)]) == 0
    want = 0o666 & ~umask
    for f in ("result.npz", "summary.json", "plot.png"):
        assert _mode(out / f) == want, f
    assert _mode(gif) == want and _mode(png) == want


def test_gait_files_follow_the_umask_too(umask, tmp_path):
    from monopod.gaits import load_gait, save_gait
    from monopod.gaits.library import library_dir

    g = load_gait(library_dir() / "reference_v003.2cm_s.npz")
    p = save_gait(g, tmp_path / "g.npz")
    assert _mode(p) == 0o666 & ~umask
    np.testing.assert_array_equal(load_gait(p).phases["stance"].q, g.phases["stance"].q)
