#!/usr/bin/env python3
"""Mutation check: does the test suite catch deliberate one-line bugs?

Each mutant in ``tools/mutants.toml`` names a source file, an exact snippet of it, its
replacement, the reason it matters and the tests that should catch it. For every selected
mutant this tool copies the repository (tracked and untracked-but-not-ignored files, as
snapshotted when the run starts) into a temporary directory, applies the one change there,
and runs ``pytest -x`` on the mutant's tests with that copy first on the path and a fresh,
private ``NUMBA_CACHE_DIR`` (so no compiled code is shared between mutants or with the
working tree). Outcomes:

- caught: a test failed (or errored, or timed out);
- survived: every test passed: a gap in the suite, or a mutant to mark equivalent;
- equivalent: survived, and the list says why the change cannot alter behaviour;
- stale: the snippet is not (exactly once) in the file any more: update the list;
- error: the run itself went wrong (no tests collected, bad test path).

A baseline run of the same tests on the unmutated copy comes first (disable with
``--no-baseline``): a mutant only counts as caught if those tests pass without it.

    python tools/mutants.py --list                 # check the snippets, run nothing
    python tools/mutants.py                        # everything (slow: ~1 min per mutant)
    python tools/mutants.py --only 'jump-*,slip-*' --jobs 1 --json /tmp/mutants.json
    python tools/mutants.py --file src/monopod/gaits/validate.py

Exit status: 0 when every selected mutant is caught or equivalent, 1 otherwise.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_LIST = Path(__file__).resolve().with_name("mutants.toml")
REQUIRED = ("id", "file", "old", "new", "why", "tests")


@dataclass
class Mutant:
    id: str
    file: str
    old: str
    new: str
    why: str
    tests: list[str]
    after: str = ""  # anchor: the snippet is looked for after the first occurrence of this
    equivalent: str = ""  # why the change cannot alter behaviour (then surviving is fine)


@dataclass
class Outcome:
    id: str
    file: str
    status: str  # caught, survived, equivalent, stale, error
    detail: str = ""
    seconds: float = 0.0
    failing: list[str] = field(default_factory=list)


def load_mutants(path: Path) -> list[Mutant]:
    data = tomllib.loads(path.read_text())
    out, seen = [], set()
    for i, d in enumerate(data.get("mutant", [])):
        missing = [k for k in REQUIRED if k not in d]
        if missing:
            raise SystemExit(f"{path}: mutant #{i + 1} lacks {missing}")
        unknown = set(d) - {f for f in Mutant.__dataclass_fields__}
        if unknown:
            raise SystemExit(f"{path}: mutant {d['id']!r} has unknown keys {sorted(unknown)}")
        if d["id"] in seen:
            raise SystemExit(f"{path}: duplicate mutant id {d['id']!r}")
        if d["old"] == d["new"]:
            raise SystemExit(f"{path}: mutant {d['id']!r} changes nothing")
        seen.add(d["id"])
        out.append(Mutant(**d))
    return out


def locate(text: str, m: Mutant) -> tuple[int, str]:
    """(offset of the snippet, problem): problem is '' when it occurs exactly once (after the
    anchor if one is given)."""
    start = 0
    if m.after:
        start = text.find(m.after)
        if start < 0:
            return -1, f"anchor {m.after!r} not found"
    first = text.find(m.old, start)
    if first < 0:
        return -1, "snippet not found"
    if text.find(m.old, first + 1) >= 0 and not m.after:
        return -1, "snippet occurs more than once (give an `after` anchor)"
    return first, ""


def repo_files(root: Path) -> list[str]:
    try:
        r = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard",
                            "-z"], cwd=root, capture_output=True, check=True)
        return [f for f in r.stdout.decode().split("\0") if f and (root / f).is_file()]
    except (OSError, subprocess.CalledProcessError):
        return [str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()
                and not any(part in ("__pycache__", ".git", ".venv") for part in p.parts)]


def make_copy(files: list[str], dest: Path, source: Path = ROOT) -> None:
    for f in files:
        target = dest / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source / f, target)


def run_tests(copy: Path, tests: list[str], python: str, timeout: float,
              cache: Path) -> tuple[int | None, str, float]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHON"))}
    env.update(PYTHONPATH=str(copy / "src"), NUMBA_CACHE_DIR=str(cache), CI="true",
               MPLBACKEND="Agg")
    probe = subprocess.run([python, "-c", "import monopod; print(monopod.__file__)"],
                           cwd=copy, env=env, capture_output=True, text=True, timeout=300)
    where = probe.stdout.strip()
    if probe.returncode != 0 or not Path(where).resolve().is_relative_to(copy.resolve()):
        return 4, f"monopod imports from {where or probe.stderr.strip()[-300:]}, not the copy", 0
    t0 = time.perf_counter()
    try:
        r = subprocess.run([python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                            *tests], cwd=copy, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) \
            else (exc.stdout or "")
        return None, out, time.perf_counter() - t0
    return r.returncode, r.stdout + r.stderr, time.perf_counter() - t0


def failing_tests(output: str) -> list[str]:
    return re.findall(r"^(?:FAILED|ERROR) (\S+)", output, re.M)


def run_mutant(m: Mutant, files: list[str], args, source: Path = ROOT) -> Outcome:
    """Apply `m` to a fresh copy of `source` (the snapshot taken at the start) and test it."""
    text = (source / m.file).read_text()
    at, problem = locate(text, m)
    if problem:
        return Outcome(m.id, m.file, "stale", problem)
    tmp = Path(tempfile.mkdtemp(prefix=f"mutant-{m.id}-"))
    try:
        copy = tmp / "repo"
        make_copy(files, copy, source)
        (copy / m.file).write_text(text[:at] + m.new + text[at + len(m.old):])
        rc, out, secs = run_tests(copy, m.tests, args.python, args.timeout, tmp / "numba-cache")
    finally:
        if args.keep:
            print(f"  kept {tmp}", flush=True)
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    fails = failing_tests(out)
    if rc is None:
        status, detail = "caught", f"timeout after {args.timeout:.0f} s"
    elif rc == 0:
        status, detail = ("equivalent", m.equivalent) if m.equivalent else ("survived", "")
    elif rc in (1, 2, 3):
        status = "caught"
        detail = "tests failed" if rc == 1 else "collection or import error"
        if m.equivalent:
            detail += " (but the list marks it equivalent: fix the list)"
            status = "error"
    else:
        status, detail = "error", f"pytest exit {rc}: " + out.strip()[-400:]
    return Outcome(m.id, m.file, status, detail, round(secs, 1), fails)


def baseline(mutants: list[Mutant], files: list[str], args, source: Path) -> None:
    tests = sorted({t.split("::")[0] for m in mutants for t in m.tests})
    with tempfile.TemporaryDirectory(prefix="mutant-baseline-") as tmp:
        copy = Path(tmp) / "repo"
        make_copy(files, copy, source)
        print(f"baseline: {len(tests)} test files on the unmutated copy ...", flush=True)
        rc, out, secs = run_tests(copy, tests, args.python, args.timeout * 3,
                                  Path(tmp) / "numba-cache")
    if rc != 0:
        raise SystemExit(f"baseline failed (exit {rc}): the tests must pass unmutated\n"
                         + out[-3000:])
    print(f"baseline passed in {secs:.0f} s", flush=True)


def select(mutants: list[Mutant], only: str | None, file: str | None) -> list[Mutant]:
    out = mutants
    if only:
        pats = [p.strip() for p in only.split(",") if p.strip()]
        out = [m for m in out if any(fnmatch.fnmatchcase(m.id, p) for p in pats)]
    if file:
        want = Path(file).as_posix().removeprefix("./")
        out = [m for m in out if m.file == want or m.file.endswith("/" + want)]
    return out


def tally(outcomes: list[Outcome]) -> dict[str, int]:
    t = {"mutants": len(outcomes)}
    for s in ("caught", "survived", "equivalent", "stale", "error"):
        t[s] = sum(o.status == s for o in outcomes)
    return t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mutants", type=Path, default=DEFAULT_LIST, help="the mutant list (TOML)")
    ap.add_argument("--only", help="comma-separated id patterns (fnmatch), e.g. 'jump-*,slip-*'")
    ap.add_argument("--file", help="only the mutants of this source file")
    ap.add_argument("--list", action="store_true", help="check the snippets and list; no runs")
    ap.add_argument("--jobs", type=int, default=1, help="mutants run at once (default 1)")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds per mutant run")
    ap.add_argument("--python", default=sys.executable, help="interpreter with the test deps")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copies")
    ap.add_argument("--json", type=Path, help="write the outcomes and the tally here")
    args = ap.parse_args(argv)

    mutants = select(load_mutants(args.mutants), args.only, args.file)
    if not mutants:
        print("no mutant selected")
        return 1
    if args.list:
        bad = 0
        for m in mutants:
            _, problem = locate((ROOT / m.file).read_text(), m)
            bad += bool(problem)
            mark = "STALE " + problem if problem else ("equivalent" if m.equivalent else "ok")
            print(f"{m.id:38s} {m.file:40s} {mark}")
        print(f"{len(mutants)} mutants, {bad} stale")
        return 1 if bad else 0

    files = repo_files(ROOT)
    # one snapshot of the working tree: edits made while the (long) run goes on do not leak
    # into later mutants
    snap_dir = tempfile.TemporaryDirectory(prefix="mutant-snapshot-")
    snapshot = Path(snap_dir.name)
    make_copy(files, snapshot)
    live = [m for m in mutants if not locate((snapshot / m.file).read_text(), m)[1]]
    if live and not args.no_baseline:
        baseline(live, files, args, snapshot)
    outcomes: list[Outcome] = []
    t_all = time.perf_counter()
    with snap_dir, ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = {pool.submit(run_mutant, m, files, args, snapshot): m for m in mutants}
        for fut in as_completed(futures):
            o = fut.result()
            outcomes.append(o)
            first = f" [{o.failing[0]}]" if o.failing else ""
            print(f"{o.status:10s} {o.id:38s} {o.seconds:6.0f} s  {o.detail}{first}",
                  flush=True)
    order = {m.id: i for i, m in enumerate(mutants)}
    outcomes.sort(key=lambda o: order[o.id])
    t = tally(outcomes)
    print("\n" + ", ".join(f"{k} {v}" for k, v in t.items())
          + f"  ({time.perf_counter() - t_all:.0f} s)")
    for o in outcomes:
        if o.status in ("survived", "stale", "error"):
            print(f"  {o.status}: {o.id} ({o.file}) {o.detail}")
    if args.json:
        args.json.write_text(json.dumps({"tally": t, "outcomes": [asdict(o) for o in outcomes]},
                                        indent=1) + "\n")
    return 0 if t["survived"] == t["stale"] == t["error"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
