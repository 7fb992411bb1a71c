"""The README's front door cannot drift from the program (issue 18, item 4): every `bash`
and `python` block of README.md runs as written, against the installed package, and shows
what it says; every usage block lists exactly the options its subcommand takes, with the
parser's defaults.

Smoke mode (the default, for CI): simulated durations and episode lengths are cut to
`SMOKE_S` seconds (`--duration`, `duration_s=`, `max_episode_s=`), plotted and animated
windows to `SMOKE_WINDOW_S` (`--end`), the commands run through the `monopod` entry point in
this process, and the commands of `PARSED_ONLY` (`monopod reproduce`: even `--quick` is 133
runs) are only parsed. `MONOPOD_README_FULL=1` runs every block verbatim, through the
installed `monopod` script. In either mode the set-up blocks' `python3 -m venv` and
`pip install` steps are skipped (the package under test is installed already), the test
command block is left to tests/test_ci.py (which checks that .ci/run runs it), and every
scenario, simulation, Python run and environment episode a block starts must hop its whole
duration without a fall."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from monopod.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
FULL = os.environ.get("MONOPOD_README_FULL") == "1"
SMOKE_S = 10.0  # smoke mode: the longest simulated run or episode, s
SMOKE_WINDOW_S = 2.0  # smoke mode: the longest plotted or animated window, s
BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
HOPPING = {"scenario", "simulate"}  # subcommands whose run must hop its whole duration
TIMED = {"scenario", "simulate", "sweep", "falls"}  # subcommands with a --duration
# smoke mode parses these (even `--quick` is 133 runs; a tuning or a training is minutes; a
# soup needs fine-tunings; their CI runs are tests/test_falls_tune.py,
# tests/test_learning_train.py and tests/test_soup.py)
PARSED_ONLY = {"reproduce", "tune", "train", "soup"}
NO_EXAMPLE = {"gait library"}  # a usage block but no example to run (regenerating the
#                                library takes minutes)


def blocks(lang: str) -> list[str]:
    return [body for kind, body in BLOCK.findall(README) if kind == lang]


def monopod_cmd() -> list[str]:
    exe = Path(sys.executable).parent / "monopod"
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "monopod.cli"]


def _subparsers():
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    parsers = dict(sub)
    gait = next(a for a in sub["gait"]._actions if a.dest == "gait_command").choices
    parsers.update({f"gait {k}": v for k, v in gait.items()})
    del parsers["gait"]
    return parsers


def _command_name(argv: list[str]) -> str:
    return f"gait {argv[1]}" if argv[0] == "gait" else argv[0]


def run_blocks() -> list[str]:
    """The bash blocks this test runs: all but the test command's (tests/test_ci.py checks
    that one is what .ci/run runs)."""
    return [b for b in blocks("bash") if "pytest" not in b]


# -- turning the README's lines into the commands run ------------------------------------------
def commands(block: str) -> list[list[str]]:
    """The monopod commands of a bash block, each as the argument list after `monopod`;
    set-up steps (venv, pip) dropped."""
    out = []
    for line in block.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        for part in line.split("&&"):
            argv = shlex.split(part)
            if argv[:3] == ["python3", "-m", "venv"] or (len(argv) > 1 and argv[1] == "install"
                                                          and argv[0].endswith("pip")):
                continue
            assert Path(argv[0]).name == "monopod", f"not a monopod command: {part!r}"
            out.append(argv[1:])
    return out


def _set_option(argv: list[str], opt: str, cap: float, *, add: bool) -> list[str]:
    argv = list(argv)
    if opt in argv:
        i = argv.index(opt) + 1
        argv[i] = f"{min(float(argv[i]), cap):g}"
    elif add:
        argv += [opt, f"{cap:g}"]
    return argv


def smoke(argv: list[str]) -> list[str]:
    """The smoke version of one command: durations and windows cut short."""
    if FULL:
        return argv
    name = _command_name(argv)
    if name in TIMED:
        argv = _set_option(argv, "--duration", SMOKE_S, add=True)
    if name in {"plot", "animate"}:
        argv = _set_option(argv, "--end", SMOKE_WINDOW_S, add=False)
    return argv


def smoke_python(code: str) -> str:
    if FULL:
        return code
    return re.sub(r"\b(duration_s|max_episode_s)=([0-9.]+)",
                  lambda m: f"{m.group(1)}={min(float(m.group(2)), SMOKE_S)!r}", code)


def _option_value(argv: list[str], opt: str) -> str | None:
    return argv[argv.index(opt) + 1] if opt in argv else None


def check_outputs(argv: list[str], cwd: Path) -> None:
    """What the command says it writes is there; a scenario or simulation hopped its whole
    duration."""
    name = _command_name(argv)
    out = _option_value(argv, "--out")
    if name in HOPPING:
        folder = cwd / (out or f"runs/{name}")
        s = json.loads((folder / "summary.json").read_text())
        assert not s["fell"], (argv, s["failure"], s["failure_time_s"])
        duration = float(_option_value(argv, "--duration") or
                         build_parser().parse_args(argv).duration)
        assert s["duration_s"] == pytest.approx(duration, abs=1e-6), (argv, s["duration_s"])
        assert (folder / "result.npz").is_file()
        assert ("--no-plot" in argv) != (folder / "plot.png").is_file()
    elif name == "sweep":
        assert (cwd / (out or "runs/sweep") / "runs.parquet").is_file()
    elif name == "reproduce":
        folder = cwd / (out or ("runs/reproduce-quick" if "--quick" in argv else "runs/reproduce"))
        assert (folder / "study.json").is_file() and (folder / "table1.json").is_file()
        assert ("--no-report" in argv) != (folder / "report" / "report.html").is_file()
    elif name == "falls":
        folder = cwd / (out or "runs/falls")
        rows = [json.loads(t) for t in (folder / "falls.jsonl").read_text().splitlines()]
        assert rows and (folder / "falls.md").is_file()
    elif name == "report":
        study = cwd / argv[1]
        assert ((cwd / out) if out else study / "report").joinpath("report.html").is_file()
    elif out is not None:
        assert (cwd / out).is_file(), argv
    elif name == "animate":
        assert Path(cwd / argv[1]).with_suffix(".gif").is_file()


def run_monopod(argv: list[str], cwd: Path) -> None:
    """`monopod argv` in `cwd`: the installed `monopod` script in full mode; in smoke mode
    its entry point (`monopod.cli:main`) in this process, which spares each command the
    imports and the loading of the compiled kernels."""
    if FULL:
        env = dict(os.environ, MPLBACKEND="Agg")
        p = subprocess.run(monopod_cmd() + argv, cwd=cwd, env=env, capture_output=True,
                           text=True, timeout=3600)
        assert p.returncode == 0, f"monopod {shlex.join(argv)}\n{p.stdout}\n{p.stderr}"
        return
    from monopod.cli import main

    here = os.getcwd()
    os.chdir(cwd)
    try:
        rc = main(list(argv))
    finally:
        os.chdir(here)
    assert rc == 0, f"monopod {shlex.join(argv)} exited {rc}"


# -- the tests ----------------------------------------------------------------------------------
def test_the_test_command_block_is_the_ci_command():
    tests = [b for b in blocks("bash") if "pytest" in b]
    assert len(tests) == 1, "one bash block gives the test command"
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert tests[0].strip() in ci


def test_every_subcommand_has_a_usage_block_and_a_runnable_example():
    runnable = {_command_name(c) for b in run_blocks() for c in commands(b)}
    examples = runnable | NO_EXAMPLE
    assert set(_subparsers()) <= examples, set(_subparsers()) - examples
    usage = {_command_name(u.split()[1:]) for u in _usage_lines()}
    assert set(_subparsers()) <= usage, set(_subparsers()) - usage


def _usage_lines() -> list[str]:
    """Each usage synopsis of the README (its continuation lines joined)."""
    out = []
    for body in blocks(""):
        for line in body.splitlines():
            if line.startswith("monopod "):
                out.append(line)
            elif line.startswith(" ") and out:
                out[-1] += " " + line.strip()
    return out


def _usage_options(line: str) -> dict[str, str | None]:
    """`--option` -> the value the synopsis shows after it (None for a flag or a metavar)."""
    opts = {}
    for m in re.finditer(r"(--(?:\[no-\])?[a-z][a-z-]*)(?: ([^\s\]\[()]+))?", line):
        name, value = m.group(1), m.group(2)
        if value is not None and (value[0].isupper() or not value[0].isalnum()):
            value = None  # a metavar (CM_S, FILE.npz, ...), the next option or a `|`
        opts[name] = value
    return opts


@pytest.mark.parametrize("line", _usage_lines(), ids=lambda u: " ".join(u.split()[:3]))
def test_usage_blocks_match_the_parser(line):
    """The synopsis names exactly the subcommand's options; a default it shows is the
    parser's; a choice list it shows is the parser's."""
    words = line.split()
    name = _command_name(words[1:])
    parser = _subparsers()[name]
    shown = _usage_options(line)
    actions = {}
    for a in parser._actions:
        for o in a.option_strings:
            actions[o] = a
    want = set()
    for a in parser._actions:
        if not a.option_strings or a.dest == "help":
            continue
        if any(o.startswith("--no-") for o in a.option_strings) and len(a.option_strings) == 2:
            want.add("--[no-]" + a.option_strings[0].lstrip("-"))
        else:
            want.add(a.option_strings[0])
    assert set(shown) == want, (name, sorted(set(shown) ^ want))
    for opt, value in shown.items():
        if value is None or opt.startswith("--[no-]"):
            continue
        a = actions[opt]
        if a.choices:
            assert set(value.split("|")) == set(a.choices), (name, opt, value)
        elif a.default is not None:
            if isinstance(a.default, (int, float)):
                assert float(value) == pytest.approx(float(a.default)), (name, opt, value)
            else:
                assert value == a.default, (name, opt, value)


def test_bash_blocks_run_and_show_what_they_say(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    parser = build_parser()
    ran = []
    for block in run_blocks():
        for argv in commands(block):
            argv = smoke(argv)
            if _command_name(argv) in PARSED_ONLY and not FULL:
                parser.parse_args(argv)
                continue
            run_monopod(argv, tmp_path)
            check_outputs(argv, tmp_path)
            ran.append(argv)
    assert {_command_name(a) for a in ran} >= {"scenario", "simulate", "plot", "animate",
                                               "gait optimize", "sweep", "report"}


def _results(ns: dict):
    from monopod import SimulationResult
    from monopod.scenarios import ScenarioRun

    for name, v in ns.items():
        if isinstance(v, ScenarioRun):
            yield name, v.result
        elif isinstance(v, SimulationResult):
            yield name, v


@pytest.mark.parametrize("index", range(len(blocks("python"))))
def test_python_blocks_run_and_hop_their_whole_duration(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    code = smoke_python(blocks("python")[index])
    durations = [float(v) for v in re.findall(r"\bduration_s=([0-9.]+)", code)]
    ns: dict = {"__name__": "readme"}
    exec(compile(code, f"README.md python block {index}", "exec"), ns)
    results = dict(_results(ns))
    for name, r in results.items():
        assert not r.failed, (name, r.failure_reason, r.summary()["duration_s"])
        assert r.summary()["duration_s"] in [pytest.approx(d) for d in durations], name
    if "terminated" in ns:  # an environment episode: it ran to its time limit
        assert not ns["terminated"] and ns["truncated"], ns["info"].get("failure")
        assert not ns["info"]["episode"]["fell"], ns["info"]["episode"]
    assert results or "terminated" in ns, "the block runs nothing this test checks"
    if "run.npz" in code:
        assert Path("run.npz").is_file()


def test_smoke_mode_cuts_every_duration():
    """The smoke rewrite reaches every timed command and Python run (else CI would run the
    README's 150 s and 3000 s runs in full)."""
    if FULL:
        pytest.skip("MONOPOD_README_FULL=1 runs verbatim")
    for block in run_blocks():
        for argv in commands(block):
            s = smoke(argv)
            if _command_name(s) in TIMED:
                assert float(_option_value(s, "--duration")) <= SMOKE_S, s
    for code in blocks("python"):
        for v in re.findall(r"\b(?:duration_s|max_episode_s)=([0-9.]+)", smoke_python(code)):
            assert float(v) <= SMOKE_S


def test_the_picture_is_in_the_repository():
    pics = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README)
    assert len(pics) == 1 and (ROOT / pics[0]).is_file(), pics
