"""Smoke run on a newer Python (called by .ci/run): the installed package imports, simulates
and solves a gait, with the physics checked, not only the exit code."""

from __future__ import annotations

import sys
import time

import casadi
import numba
import numpy as np

from monopod import Monopod, RobotParams, State, simulate, terrain
from monopod.control import raibert_hopper
from monopod.gaits import GaitOptions, optimize_gait
from monopod.gaits.validate import collocation_residuals
from monopod.simulator import energy_account

print(f"python {sys.version.split()[0]}, numpy {np.__version__}, numba {numba.__version__}, "
      f"casadi {casadi.__version__}", flush=True)
p = RobotParams.reference()
m = Monopod(p)


def account(z):
    return energy_account(m, z)


t0 = time.perf_counter()
s0 = State.apex(1.2, 0.05)
r = simulate(p, terrain.Flat(), raibert_hopper(), duration_s=3.0, initial_state=s0,
             rtol=1e-11, atol=1e-12)
assert not r.failed, r.failure_reason
n_strides = r.strides()["duration"].size
drift = max(abs(account(e["z"]) - account(s0.vector())) for e in r.events())
assert n_strides >= 5 and drift < 1e-8, (n_strides, drift)
print(f"simulation: 3 s, {n_strides} strides, energy account closes to {drift:.1e} "
      f"({time.perf_counter() - t0:.1f} s with compilation)", flush=True)

t0 = time.perf_counter()
g = optimize_gait(p, 0.0860, options=GaitOptions(n_flight=10, n_stance=10))
res = collocation_residuals(g)
assert g.info["success"], g.info
assert max(res["dynamics"], res["collocation"], res["periodicity"]) < 1e-6, res
print(f"gait solve: 14.5 cm/s, {g.work_positive_J:.4f} J/stride, residuals "
      f"{max(res['dynamics'], res['collocation'], res['periodicity']):.1e} "
      f"({time.perf_counter() - t0:.1f} s)", flush=True)
print("smoke run passed")
