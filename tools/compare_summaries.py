"""Compare two summary.json files number by number (relative tolerance, default 1e-9).

    python tools/compare_summaries.py A/summary.json B/summary.json [--rtol 1e-9]

Timing keys (wall_s, compile_s) are skipped; every other number, string and list must
agree. Prints the largest relative difference and each key beyond the tolerance; exit 1 if
any.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

SKIP = {"wall_s", "compile_s"}


def walk(a, b, path, out):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in SKIP:
                continue
            if k not in a or k not in b:
                out.append((f"{path}.{k}", math.inf, "missing on one side"))
                continue
            walk(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append((path, math.inf, f"lengths {len(a)} != {len(b)}"))
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, int | float) \
            or not isinstance(b, int | float):
        if a != b:
            out.append((path, math.inf, f"{a!r} != {b!r}"))
    else:
        d = 0.0 if a == b else abs(a - b) / max(abs(a), abs(b))
        out.append((path, d, f"{a!r} vs {b!r}"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--rtol", type=float, default=1e-9)
    a = ap.parse_args(argv)
    with open(a.a) as fa, open(a.b) as fb:
        out: list = []
        walk(json.load(fa), json.load(fb), "", out)
    worst = max((d for _, d, _ in out), default=0.0)
    bad = [(p, d, t) for p, d, t in out if d > a.rtol]
    print(f"{len(out)} values compared, largest relative difference {worst:.3g}, "
          f"{len(bad)} beyond {a.rtol:g}")
    for p, d, t in bad:
        print(f"  {p}: {t} ({d:.3g})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
