"""Where numba's compile time goes: run a command in-process with numba's event listeners
installed, then print the compile time per dispatcher (inclusive and exclusive of nested
compiles), per signature count, and per compiler pass.

    NUMBA_CACHE_DIR=$(mktemp -d) python tools/compile_profile.py scenario 5 --terrain rough \
        --sigma-cm 0.5 --duration 0.05 --no-plot --out /tmp/prof

Arguments are those of `monopod`; `--env` instead takes the first Gymnasium step.
"""

from __future__ import annotations

import collections
import json
import os
import sys
import time

from numba.core import event as ev


class _Listener(ev.Listener):
    def __init__(self):
        self.stack = []
        self.incl = collections.defaultdict(float)
        self.excl = collections.defaultdict(float)
        self.count = collections.Counter()
        self.top = set()
        self.args = collections.defaultdict(list)

    @staticmethod
    def _name(event):
        d = event.data["dispatcher"]
        f = d.py_func
        return f"{f.__module__}.{f.__qualname__}"

    def on_start(self, event):
        self.stack.append([self._name(event), time.perf_counter(), 0.0])
        self.args[self._name(event)].append(str(event.data["args"]))

    def on_end(self, event):
        name, t0, child = self.stack.pop()
        dt = time.perf_counter() - t0
        self.incl[name] += dt
        self.excl[name] += dt - child
        self.count[name] += 1
        if self.stack:
            self.stack[-1][2] += dt
        else:
            self.top.add(name)


class _Passes(ev.Listener):
    """Exclusive time per compiler pass kind (a pass that compiles a callee, type inference
    mostly, does not count the callee's passes)."""

    def __init__(self):
        self.t = collections.defaultdict(float)
        self.stack = []

    def on_start(self, event):
        self.stack.append([event.data["name"].split(" [")[0], time.perf_counter(), 0.0])

    def on_end(self, event):
        name, t0, child = self.stack.pop()
        dt = time.perf_counter() - t0
        self.t[name] += dt - child
        if self.stack:
            self.stack[-1][2] += dt


def main() -> None:
    args = sys.argv[1:]
    lis, passes = _Listener(), _Passes()
    ev.register("numba:compile", lis)
    ev.register("numba:run_pass", passes)
    c0, t0 = time.process_time(), time.perf_counter()
    if args and args[0] == "--env":
        import gymnasium as gym

        import monopod.envs  # noqa: F401

        e = gym.make("monopod/Hopper-v0", sigma_cm=1.0)
        e.reset(seed=0)
        e.step(e.action_space.sample())
    else:
        from monopod.cli import main as cli_main

        cli_main(args)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    top = sorted(lis.excl.items(), key=lambda kv: -kv[1])
    print(f"\ntotal wall {wall:.1f} s, cpu {cpu:.1f} s, load {os.getloadavg()[0]:.2f}; "
          f"compile (top level) {sum(lis.incl[n] for n in lis.top):.1f} s")
    print(f"{'exclusive s':>11} {'inclusive s':>11} {'n':>3}  dispatcher")
    for name, t in top[:45]:
        print(f"{t:11.2f} {lis.incl[name]:11.2f} {lis.count[name]:3d}  {name}")
    print(f"sum exclusive {sum(lis.excl.values()):.1f} s over {sum(lis.count.values())} "
          "compiles")
    print("\ncompiled more than once (the signatures):")
    for name, sigs in lis.args.items():
        if len(sigs) > 1:
            print(f"  {name}")
            for sig in sigs:
                print(f"      {sig}")
    print("\npasses (s):")
    for name, t in sorted(passes.t.items(), key=lambda kv: -kv[1])[:15]:
        print(f"{t:9.2f}  {name}")
    out = os.environ.get("PROFILE_JSON")
    if out:
        with open(out, "w") as fh:
            json.dump({"wall": wall, "cpu": cpu, "excl": lis.excl, "incl": lis.incl,
                       "count": lis.count, "passes": passes.t}, fh, indent=1)


if __name__ == "__main__":
    main()
