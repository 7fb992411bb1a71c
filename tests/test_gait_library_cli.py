"""`monopod gait library` writes to a folder you give; the installed copy is replaced only on
request, and a failed solve leaves the target folder as it was (issue 8, item 11)."""

from __future__ import annotations

import pytest

from monopod.cli import main
from monopod.errors import ParameterError
from monopod.gaits import library


def _snapshot(d):
    return sorted((p.name, p.stat().st_mtime_ns) for p in d.iterdir())


def test_no_default_target(capsys):
    before = _snapshot(library.library_dir())
    with pytest.raises(SystemExit) as e:
        main(["gait", "library"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--replace-package-data" in err
    assert _snapshot(library.library_dir()) == before
    with pytest.raises(ParameterError, match="replace_package_data"):
        library.build_library()


@pytest.mark.parametrize("argv, want", [
    (["--out", "{d}/lib"], ("{d}/lib", False)),
    (["--replace-package-data"], (None, True)),
])
def test_the_cli_passes_the_choice_on(argv, want, tmp_path, monkeypatch, capsys):
    seen = []

    def fake_build(out_dir=None, *a, verbose=True, replace_package_data=False, **k):
        seen.append((out_dir, replace_package_data))
        return {"gaits": [], "convergence": {"first_attempt": 0, "solves": 0},
                "build_time_s": 0.0}

    monkeypatch.setattr(library, "build_library", fake_build)
    assert main(["gait", "library", *[a.replace("{d}", str(tmp_path)) for a in argv]]) == 0
    assert seen == [(want[0].replace("{d}", str(tmp_path)) if want[0] else None, want[1])]


def test_a_library_of_your_own_and_a_failed_build_that_writes_nothing(tmp_path, monkeypatch):
    out = tmp_path / "lib"
    idx = library.build_library(out, speeds_cm_s=(0.0, 3.2), families=("standard",),
                                verbose=False)
    assert [e["speed_cm_s"] for e in library.list_library(out)] == [0.0, 3.2]
    assert sorted(p.name for p in out.iterdir()) == [
        "index.json", "reference_v000.0cm_s.npz", "reference_v003.2cm_s.npz"]
    assert idx["convergence"]["solves"] == 2

    real = library._solve_with_fallback
    calls = []

    def fail_second(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise library.GaitOptimizationError("no gait found (test)")
        return real(*a, **k)

    monkeypatch.setattr(library, "_solve_with_fallback", fail_second)
    target = tmp_path / "lib2"
    with pytest.raises(library.GaitOptimizationError):
        library.build_library(target, speeds_cm_s=(0.0, 3.2), families=("standard",),
                              verbose=False)
    assert not target.exists()  # nothing half-built
