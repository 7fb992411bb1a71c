"""The mutation tool's own mechanics (fast; the slow mutation run itself is not in CI):
its list is well formed and covers the areas, snippets are found by text, a snippet that no
longer matches is reported stale (never caught), and the filters select what they say."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("mutants_tool", ROOT / "tools" / "mutants.py")
tool = importlib.util.module_from_spec(spec)
sys.modules["mutants_tool"] = tool
spec.loader.exec_module(tool)


def test_the_list_is_well_formed_and_covers_model_simulator_and_gaits():
    ms = tool.load_mutants(tool.DEFAULT_LIST)
    assert len(ms) >= 30
    assert len({m.id for m in ms}) == len(ms)
    for m in ms:
        assert (ROOT / m.file).is_file(), m.id
        assert m.why.strip() and m.tests, m.id
        for t in m.tests:
            assert (ROOT / t.split("::")[0]).is_file(), (m.id, t)
    files = {m.file for m in ms}
    for part in ("params.py", "model/dynamics.py", "simulator/integrator.py",
                 "simulator/events.py", "simulator/transitions.py", "simulator/loop.py",
                 "simulator/contact.py", "simulator/layout.py", "simulator/result.py",
                 "gaits/validate.py", "gaits/gait.py"):
        assert any(f.endswith(part) for f in files), part


def test_snippets_are_found_by_text_once_or_after_an_anchor():
    m = tool.Mutant("x", "f.py", old="a = 1", new="a = 2", why="w", tests=["t"])
    assert tool.locate("b = 0\na = 1\n", m) == (6, "")
    assert tool.locate("a = 0\n", m)[1] == "snippet not found"
    assert "more than once" in tool.locate("a = 1\na = 1\n", m)[1]
    m.after = "def g"
    text = "a = 1\ndef g():\n    a = 1\n"
    assert tool.locate(text, m) == (text.rindex("a = 1"), "")
    assert "anchor" in tool.locate("a = 1\n", m)[1]


def test_a_snippet_that_no_longer_matches_is_stale_not_caught(tmp_path):
    m = tool.Mutant("gone", "src/monopod/params.py", old="this text is not in the file",
                    new="x", why="w", tests=["tests/test_params.py"])
    o = tool.run_mutant(m, [], None)  # returns before copying or running anything
    assert o.status == "stale" and o.seconds == 0.0


def test_filters_select_by_id_pattern_and_by_file():
    ms = tool.load_mutants(tool.DEFAULT_LIST)
    jump = tool.select(ms, "jump-*", None)
    assert jump and all(m.id.startswith("jump-") for m in jump)
    gaits = tool.select(ms, None, "src/monopod/gaits/validate.py")
    assert gaits and all(m.file == "src/monopod/gaits/validate.py" for m in gaits)
    assert tool.select(ms, "jump-*,slip-*", None) == [m for m in ms if m.id.startswith(
        ("jump-", "slip-"))]


def test_bad_lists_are_rejected(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('[[mutant]]\nid = "a"\nfile = "f"\nold = "x"\nnew = "x"\nwhy = "w"\n'
                 'tests = ["t"]\n')
    with pytest.raises(SystemExit, match="changes nothing"):
        tool.load_mutants(p)
    p.write_text('[[mutant]]\nid = "a"\nfile = "f"\nold = "x"\n')
    with pytest.raises(SystemExit, match="lacks"):
        tool.load_mutants(p)


def test_every_test_the_list_names_exists():
    """Every test a mutant names is collected; where a module skips for want of the training
    extra (the suite's first pass in CI), its tests are looked for in its source instead."""
    import importlib.util
    import os
    import re
    import subprocess

    ms = tool.load_mutants(tool.DEFAULT_LIST)
    ids = sorted({t for m in ms for t in m.tests if "::" in t})
    if not all(importlib.util.find_spec(m) for m in ("torch", "stable_baselines3")):
        needs = {i for i in ids if i.startswith("tests/test_learning_train.py::")}
        src = (ROOT / "tests" / "test_learning_train.py").read_text()
        for i in sorted(needs):
            name = i.split("::")[1]
            assert re.search(rf"^def {re.escape(name)}\(", src, re.M), i
        ids = [i for i in ids if i not in needs]
    r = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p",
                        "no:cacheprovider", *ids], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
