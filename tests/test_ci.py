"""The CI script runs exactly the test command README.md gives, and the package declares the
Python versions CI exercises."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    m = re.search(r"Run the whole test suite.*?```bash\n(.+?)\n```", readme, re.S)
    assert m, "README.md must give the test command in a bash block"
    command = m.group(1).strip()
    ci_lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert command in ci_lines


def test_supported_pythons_are_declared():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["requires-python"] == ">=3.11"
    for v in ("3.11", "3.12", "3.13"):
        assert f"Programming Language :: Python :: {v}" in meta["classifiers"]
    ci = (ROOT / ".ci" / "run").read_text()
    assert "smoke.py" in ci and (ROOT / ".ci" / "smoke.py").is_file()
