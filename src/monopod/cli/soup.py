"""`monopod soup`: the weight average of fine-tuned policies (`monopod.learning.soup`).

POLICY is a policy file or a training folder (its validated policies, OUT/validated/). With
--greedy the ingredients are scored on the validation grounds (seeds 100 and up, the
training split) and kept one by one while the average does not score worse. Runs without
the training extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..terrain_spec import JOINS
from ._args import UsageError, int_type, range_type
from .train import add_validation_args


def _ingredients(names: list[str]) -> list[Path]:
    from ..learning.train import VALIDATED

    files: list[Path] = []
    for n in names:
        p = Path(n)
        if p.is_dir():
            found = sorted((p / VALIDATED).glob("steps-*.npz"))
            if not found:
                raise UsageError(f"POLICY {n!r} is a folder without validated policies "
                                 f"({p / VALIDATED}/steps-*.npz): give policy files, or a "
                                 "training folder validated with --validate-sigma-cm")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise UsageError(f"POLICY {n!r} is neither a policy file nor a training folder")
    if len(files) < 2:
        raise UsageError(f"a soup needs at least 2 policies, got {len(files)}")
    return files


def cmd_soup(a) -> int:
    from ..io import check_output_file
    from ..learning.evaluate import survived_grounds
    from ..learning.policy import LearnedPolicy, load_policy
    from ..learning.soup import average_policies, greedy_soup
    from ..learning.train import validation_record, validation_seeds

    if (a.greedy or a.top) and a.validate_sigma_cm is None:
        raise UsageError("--greedy and --top score on the validation grounds: give "
                         "--validate-sigma-cm")
    out = check_output_file("--out", a.out, ".npz")
    pols = [load_policy(f) for f in _ingredients(a.policies)]
    average_policies(pols)  # one line on a mismatch, before any run
    val = None
    if a.validate_sigma_cm is not None:
        val = validation_record(a.validate_sigma_cm, a.join, a.validate_seeds, a.validate_s,
                                None)
        seeds = validation_seeds(a.validate_seeds)

        def score(pol) -> int:
            old = pol.meta.get("validation")
            if old is not None and {**old, "survived": None} == val:
                return int(old["survived"])  # scored in training on the same grounds
            return survived_grounds(pol, sigma_cm=a.validate_sigma_cm, join=a.join,
                                    seeds=seeds, duration_s=a.validate_s, friction=a.friction)

        where = (f"{a.validate_seeds} validation grounds (seeds {val['seeds'][0]}-"
                 f"{val['seeds'][1]}), sigma {a.validate_sigma_cm:g} cm, {a.join} join, "
                 f"mu {a.friction:g}, {a.validate_s:g} s")
        if a.top:
            own = [score(p) for p in pols]
            keep = sorted(range(len(pols)), key=lambda i: -own[i])[:a.top]
            pols = [pols[i] for i in sorted(keep)]
            print(f"monopod soup: the {len(pols)} best of {len(own)} on {where}: "
                  + ", ".join(str(own[i]) for i in sorted(keep)))
    if a.greedy:
        print(f"monopod soup: greedy soup of {len(pols)} policies, scored on {where}",
              flush=True)
        chosen, best, _ = greedy_soup(pols, score, echo=lambda s: print(s, flush=True))
        pols = [pols[i] for i in chosen]
        if len(pols) < 2:
            print(f"monopod soup: no average scored at least the best ingredient's {best:g}; "
                  f"wrote nothing (the best ingredient is {pols[0].path})")
            return 1
    soup = average_policies(pols, command=a.command_line)
    if val is not None:
        s = best if a.greedy else score(soup)
        soup = LearnedPolicy(soup.net, {**soup.meta, "validation": {**val, "survived": s}})
        print(f"monopod soup: the average of {len(pols)} survives {s:g} of "
              f"{a.validate_seeds} on {where}")
    soup.save(out)
    print(f"wrote {out} (the average of {len(pols)}: "
          + ", ".join(p.path or "?" for p in pols) + ")")
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `monopod soup`."""
    sp = subparsers.add_parser(
        "soup", help="average the weights of fine-tuned policies (a model soup)",
        description="Average the network weights of policies fine-tuned from one network "
        "(monopod train --init-from; a model soup, Wortsman et al. 2022). POLICY: policy "
        "files or training folders (their validated/ policies). --greedy keeps an "
        "ingredient only if the average with it survives at least as many validation "
        "grounds (seeds 100 and up, never the evaluation seeds). Runs without the training "
        "extra.")
    sp.add_argument("policies", nargs="+", metavar="POLICY",
                    help="policy files (.npz) or training folders")
    sp.add_argument("--out", required=True, metavar="FILE", help="the soup's policy file "
                    "(.npz)")
    sp.add_argument("--greedy", action="store_true", help="greedy soup, scored on the "
                    "validation grounds (needs --validate-sigma-cm)")
    sp.add_argument("--top", type=int_type("--top", 2, 1000), default=None,
                    help="first keep the TOP best ingredients by validation (needs "
                    "--validate-sigma-cm)")
    add_validation_args(sp, "score the policies and the soup on validation grounds of "
                        "this sigma [cm]", seeds=40, seconds=150.0)
    sp.add_argument("--join", choices=list(JOINS), default="steps",
                    help="the validation grounds' join (default steps)")
    sp.add_argument("--friction", type=range_type("--friction", 0, float("inf"), "",
                                                  lo_open=True), default=1.0, metavar="MU",
                    help="friction coefficient of the validation runs (default 1)")
    sp.set_defaults(func=cmd_soup)
    return sp
