"""Energy-optimal periodic gaits by multi-phase direct collocation (docs/gaits.md), CasADi + IPOPT.

Transcription of one stride, starting at lift-off:

* phases: flight (lambda = 0) then stance (foot pinned), each with a fixed number of
  Hermite-Simpson intervals of equal length and a free duration;
* state z = [q, q', u] (12), control u' (motor velocities, quadratic on each interval, the
  Hermite-Simpson control), and algebraic q'' and (stance) lambda at every node and
  midpoint, tied by M q'' + h = S^T tau + Jc^T lambda with the SEA torque tau(q, q', u, u')
  (implicit dynamics: no symbolic inverse of M). Stance adds Jc q'' + Jc' q' = 0, the same
  acceleration-level pin the simulator integrates;
* touch-down: the foot reaches y = 0 with a downward speed of at least `td_speed` (so the
  event is transversal and a simulator finds it), then the plastic impact
  M (q'+ - q'-) = Jc^T Lambda, Jc q'+ = 0 (positions and motor states continuous);
* lift-off: the contact force is zero at the end of stance, normal and tangential;
* friction: the stance force lies inside the Coulomb cone |lambda_t| <= mu lambda_n at every
  node and midpoint (and the touch-down impulse inside the same cone), mu = `friction_mu`,
  by default 1.0, the simulator's default contact (None: unlimited friction, the paper's
  no-slip pin). The cone is written in the terrain frame; the optimizer's ground is flat
  (y = 0), so the terrain frame is the world frame, t = (1, 0), n = (0, 1);
* periodicity of every state but x, u' continuous at both phase switches, and
  x(T) - x(0) = speed * T;
* pitch gauge: the body's centre of mass is at the hip, so gravity does not see the pitch,
  and (phi, alpha, u_alpha) -> (phi + c, alpha - c, u_alpha - c) maps a stride onto another
  of the same cost (the leg's absolute angle gamma = phi + alpha is what matters). The
  optimum is a continuum; `level_body` (default) shifts the solution along that exact
  symmetry to the one whose time-mean pitch over the stride is zero, a level body (after
  the solve: a constraint in the NLP would only slow IPOPT down);
* constraints: |tau| <= params.tau_limits at every sample, foot clearance in flight
  y_foot >= clearance * e(s) at every flight sample, with a bump e(s) (peak 1 at 60% of
  flight, zero at the ends), so the foot rises at least `clearance` above the ground;
  optionally (`apex_height`) the apex of the total centre of mass at least that high above
  the ground: the com is ballistic in flight, so its apex height is the closed form
  y_com + v_y,com^2 / (2 g) of the lift-off state (smooth, no max over samples); leg length,
  pitch and body height kept well inside the simulator's failure limits;
* objective "energy": average positive motor power W+/T with W+ = sum_i int s_i dt,
  s_i >= 0, s_i >= P_i = tau_i u'_i (slack variables, no max). At a prescribed speed v this
  equals v times the positive work per distance, so it is the same minimizer, and it stays
  well defined when hopping in place (v = 0). A small penalty on the motor acceleration
  (`smoothing`) keeps u' smooth for the replay; the reported cost excludes it.
  Objective "speed": maximize distance / period (speed free, the `speed` argument is only
  the initial guess) under the same constraints and a budget W+ <= cot_max * distance;
  without some budget (or motor speed limits, which the model has not) the NLP runs to
  the speed bound.

The solver for a given (params, mesh, objective, options) is built once and cached; the speed
is an NLP parameter, so continuation in speed re-solves the same NLP from the last solution.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..errors import MonopodError, ParameterError, check_range
from ..model import Monopod
from ..model import _generated_casadi as gc
from ..params import RobotParams
from .gait import Gait, PhaseSamples
from .validate import stride_costs

NZ = 12  # state [q, q', u]
OBJECTIVES = ("energy", "speed")


@dataclass(frozen=True)
class GaitOptions:
    """Options of the transcription (normalized units)."""

    n_flight: int = 30
    n_stance: int = 30
    clearance: float = 0.04  # peak foot clearance in flight (l0)
    apex_height: float | None = None  # minimal com apex height above the ground (l0)
    td_speed: float = 0.05  # minimal downward foot speed at touch-down (sqrt(g l0))
    smoothing: float = 1e-4  # weight of mean squared motor acceleration (u'')
    # the optimum crouches onto whatever lower bound is set (2 % of energy from 0.6 to 0.9):
    # keep the leg near its rest length, with margin to the 0.5 l0 fall limit
    leg_range: tuple[float, float] = (0.9, 1.3)
    pitch_max: float = 1.0  # rad
    body_height_min: float = 0.6  # hip above the ground (l0)
    duration_range: tuple[float, float] = (0.1, 4.0)
    friction_mu: float | None = 1.0  # |lambda_t| <= mu lambda_n (stance, impact); None: no cone
    level_body: bool = True  # fix the pitch gauge: time-mean pitch zero over the stride
    cot_max: float = 0.5  # objective "speed": positive work per distance budget
    speed_max: float = 3.0  # bound of the average speed (sqrt(g l0))
    tol: float = 1e-9
    max_iter: int = 3000

    def key(self) -> tuple:
        return tuple(getattr(self, f) for f in self.__dataclass_fields__)


@dataclass
class _Var:
    sym: ca.SX
    shape: tuple[int, int]
    offset: int


@dataclass
class _Problem:
    """A built NLP: solver, variable layout and the bounds."""

    solver: Any
    layout: dict[str, _Var]
    nx: int
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    build_time: float

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        out = {}
        for name, v in self.layout.items():
            n = v.shape[0] * v.shape[1]
            out[name] = np.asarray(x[v.offset:v.offset + n]).reshape(v.shape, order="F")
        return out

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        x = np.zeros(self.nx)
        for name, v in self.layout.items():
            n = v.shape[0] * v.shape[1]
            a = np.asarray(values[name], float)
            a = a.reshape(v.shape) if a.size == n else np.broadcast_to(a, v.shape)
            x[v.offset:v.offset + n] = a.reshape(-1, order="F")
        return x


_CACHE: dict[tuple, _Problem] = {}


def _sea(q, qd, u, ud, p: np.ndarray):
    ta = p[9] * (p[13] + u[0] - q[3]) + p[11] * (ud[0] - qd[3])
    tl = p[10] * (p[14] + u[1] - q[4]) + p[12] * (ud[1] - qd[4])
    return ca.vertcat(ta, tl)


def _build(params: RobotParams, objective: str, opt: GaitOptions) -> _Problem:
    t_start = time.perf_counter()
    p = params.array()
    tau_lim = params.tau_limits
    nf, ns = opt.n_flight, opt.n_stance
    layout: dict[str, _Var] = {}
    syms: list[ca.SX] = []
    lbx: list[np.ndarray] = []
    ubx: list[np.ndarray] = []
    offset = 0

    def var(name: str, rows: int, cols: int, lo, hi) -> ca.SX:
        nonlocal offset
        s = ca.SX.sym(name, rows, cols)
        layout[name] = _Var(s, (rows, cols), offset)
        offset += rows * cols
        syms.append(ca.vec(s))
        lbx.append(np.broadcast_to(np.asarray(lo, float).reshape(-1, 1), (rows, cols))
                   .reshape(-1, order="F"))
        ubx.append(np.broadcast_to(np.asarray(hi, float).reshape(-1, 1), (rows, cols))
                   .reshape(-1, order="F"))
        return s

    inf = np.inf
    lo_z = np.array([-inf, opt.body_height_min, -opt.pitch_max, -1.5, opt.leg_range[0],
                     -20, -20, -20, -40, -20, -3.0, -0.6])
    hi_z = np.array([inf, 3.0, opt.pitch_max, 1.5, opt.leg_range[1],
                     20, 20, 20, 40, 20, 3.0, 0.6])
    T = var("T", 2, 1, opt.duration_range[0], opt.duration_range[1])  # [T_flight, T_stance]
    v_free = var("v", 1, 1, 0.0, opt.speed_max)  # speed (fixed by a constraint for "energy")
    Lam = var("Lambda", 2, 1, [-inf, 0.0], [inf, inf])  # touch-down impulse
    phases = {}
    for name, n in (("flight", nf), ("stance", ns)):
        m = 2 * n + 1
        phases[name] = {
            "n": n,
            "Z": var(f"{name}.Z", NZ, m, lo_z, hi_z),
            "A": var(f"{name}.A", 5, m, -200, 200),  # q''
            "W": var(f"{name}.W", 2, m, -30, 30),  # u'
            "S": var(f"{name}.S", 2, m, 0.0, inf),  # slack of positive power
            "L": var(f"{name}.L", 2, m, [-inf, 0.0], [inf, inf]) if name == "stance" else None,
        }
    v_par = ca.SX.sym("v_target")

    g: list[ca.SX] = []
    lbg: list[np.ndarray] = []
    ubg: list[np.ndarray] = []

    def con(expr, lo=0.0, hi=0.0) -> None:
        expr = ca.vec(ca.SX(expr))
        g.append(expr)
        k = expr.shape[0]
        lbg.append(np.broadcast_to(np.asarray(lo, float), (k,)).copy())
        ubg.append(np.broadcast_to(np.asarray(hi, float), (k,)).copy())

    work = []
    reg = 0
    S_T = ca.DM([[0, 0], [0, 0], [0, 0], [1, 0], [0, 1]])
    for pi, (name, ph) in enumerate(phases.items()):
        n, Z, A, W, S, L = ph["n"], ph["Z"], ph["A"], ph["W"], ph["S"], ph["L"]
        m = 2 * n + 1
        h = T[pi] / n
        F = []
        for j in range(m):
            q, qd, u = Z[0:5, j], Z[5:10, j], Z[10:12, j]
            a, w = A[:, j], W[:, j]
            tau = _sea(q, qd, u, w, p)
            res = gc.mass_matrix(q, p) @ a + gc.bias(q, qd, p) - S_T @ tau
            if L is not None:
                Jc = gc.contact_jacobian(q, p)
                res = res - Jc.T @ L[:, j]
                con(Jc @ a + gc.contact_jacobian_dot_qd(q, qd, p))
                if opt.friction_mu is not None:
                    mu = opt.friction_mu
                    con(ca.vertcat(mu * L[1, j] - L[0, j], mu * L[1, j] + L[0, j]), 0.0, inf)
            con(res)
            con(tau, -tau_lim, tau_lim)
            con(S[:, j] - tau * w, 0.0, inf)  # s_i >= P_i
            if name == "flight" and 0 < j < m - 1:
                s = j / (m - 1)
                bump = s**3 * (1 - s) ** 2 / (0.6**3 * 0.4**2)
                con(gc.foot(q, p)[1] - opt.clearance * bump, 0.0, inf)
            F.append(ca.vertcat(qd, a, w))
        for k in range(n):
            i0, im, i1 = 2 * k, 2 * k + 1, 2 * k + 2
            con(Z[:, im] - 0.5 * (Z[:, i0] + Z[:, i1]) - h / 8 * (F[i0] - F[i1]))
            con(Z[:, i1] - Z[:, i0] - h / 6 * (F[i0] + 4 * F[im] + F[i1]))
            work.append(h / 6 * ca.sum1(S[:, i0] + 4 * S[:, im] + S[:, i1]))
            # mean squared motor acceleration over the stride (finite differences)
            for a_, b_ in ((i0, im), (im, i1)):
                reg += ca.sumsqr(W[:, b_] - W[:, a_]) / (h / 2)
    fl, st = phases["flight"], phases["stance"]
    Zf, Zs = fl["Z"], st["Z"]
    period = T[0] + T[1]
    # touch-down: foot on the ground, approaching, plastic impact
    q_td, qd_m = Zf[0:5, -1], Zf[5:10, -1]
    Jtd = gc.contact_jacobian(q_td, p)
    con(gc.foot(q_td, p)[1])
    con((Jtd @ qd_m)[1], -inf, -opt.td_speed)
    con(Zs[0:5, 0] - q_td)
    con(Zs[10:12, 0] - Zf[10:12, -1])
    qd_p = Zs[5:10, 0]
    con(gc.mass_matrix(q_td, p) @ (qd_p - qd_m) - Jtd.T @ Lam)
    con(Jtd @ qd_p)
    if opt.friction_mu is not None:  # a plastic impact needs its impulse inside the cone too
        con(opt.friction_mu * Lam[1] - Lam[0], 0.0, inf)
        con(opt.friction_mu * Lam[1] + Lam[0], 0.0, inf)
    # lift-off: the whole contact force vanishes. lambda_n = 0 alone is not enough: a
    # tangential force left at lift-off makes the free foot accelerate (-A lambda_t), here
    # back into the ground, and a simulator then chatters; any finite friction coefficient
    # forces lambda_t -> 0 with lambda_n anyway. Then periodic (x advances by v T).
    con(st["L"][:, -1])
    con(Zf[0, 0])
    if opt.apex_height is not None:  # ballistic com: apex height from the lift-off state
        q_lo, qd_lo = Zf[0:5, 0], Zf[5:10, 0]
        vy_lo = gc.com_velocity(q_lo, qd_lo, p)[1]
        con(gc.com(q_lo, p)[1] + vy_lo * vy_lo / (2.0 * p[8]) - opt.apex_height, 0.0, inf)
    con(Zs[1:, -1] - Zf[1:, 0])
    con(Zs[0, -1] - Zf[0, 0] - v_free * period)
    con(fl["W"][:, -1] - st["W"][:, 0])
    con(st["W"][:, -1] - fl["W"][:, 0])
    w_stride = ca.sum1(ca.vertcat(*work))
    if objective == "energy":
        con(v_free - v_par)
        J = w_stride / period
    else:
        # fastest gait within a transport-cost budget: W+ <= cot_max * distance
        con(w_stride - opt.cot_max * v_free * period, -inf, 0.0)
        J = -v_free
    J = J + opt.smoothing * reg / period

    x = ca.vertcat(*syms)
    nlp = {"x": x, "f": J, "g": ca.vertcat(*g), "p": v_par}
    ipopt = {
        "print_level": 0,
        "tol": opt.tol,
        "constr_viol_tol": 1e-10,
        "acceptable_iter": 0,  # no early "acceptable" exit: we need tight defects
        "max_iter": opt.max_iter,
        "mu_strategy": "adaptive",
        "linear_solver": "mumps",
        "sb": "yes",
    }
    solver = ca.nlpsol("gait", "ipopt", nlp, {"ipopt": ipopt, "print_time": False})
    prob = _Problem(
        solver=solver, layout=layout, nx=offset,
        lbx=np.concatenate(lbx), ubx=np.concatenate(ubx),
        lbg=np.concatenate(lbg), ubg=np.concatenate(ubg),
        build_time=time.perf_counter() - t_start,
    )
    return prob


def _problem(params: RobotParams, objective: str, opt: GaitOptions) -> tuple[_Problem, bool]:
    key = (params.physics_hash(), tuple(params.tau_limits), objective, opt.key())
    if key in _CACHE:
        return _CACHE[key], False
    prob = _build(params, objective, opt)
    _CACHE[key] = prob
    return prob, True


# -- initial guesses ------------------------------------------------------------------------
def heuristic_guess(params: RobotParams, speed: float, opt: GaitOptions) -> dict[str, np.ndarray]:
    """A kinematic template of a hop (no dynamics): ballistic hip in flight with the leg
    swinging forward, a sinusoidal leg compression in stance with the foot fixed."""
    Tf, Ts = 0.7, 0.85
    l_min = 0.85
    g0 = math.asin(min(0.5, 0.5 * speed * Ts / 0.95))  # half the stance sweep
    out: dict[str, np.ndarray] = {"T": np.array([Tf, Ts]), "v": np.array([speed]),
                                  "Lambda": np.array([0.0, 0.1])}
    for name, n, dur in (("flight", opt.n_flight, Tf), ("stance", opt.n_stance, Ts)):
        m = 2 * n + 1
        s = np.linspace(0.0, 1.0, m)
        t = s * dur
        q = np.zeros((m, 5))
        if name == "flight":
            y0 = math.cos(g0)
            vy0 = 0.5 * Tf
            q[:, 0] = speed * t
            q[:, 1] = y0 + vy0 * t - 0.5 * t**2
            gam = -g0 + 2 * g0 * (3 * s**2 - 2 * s**3)
            q[:, 4] = 1.0
        else:
            gam = g0 - 2 * g0 * s
            leg = 1.0 - (1.0 - l_min) * np.sin(np.pi * s)
            xf = speed * Tf + math.sin(g0)
            q[:, 0] = xf - leg * np.sin(gam)
            q[:, 1] = leg * np.cos(gam)
            q[:, 4] = leg
        q[:, 3] = gam
        qd = np.gradient(q, t, axis=0)
        qdd = np.gradient(qd, t, axis=0)
        u = np.zeros((m, 2))
        u[:, 0] = q[:, 3] - params.alpha0
        u[:, 1] = q[:, 4] - params.l0
        lam = np.zeros((m, 2))
        if name == "stance":
            lam[:, 1] = 1.0 + 1.5 * np.sin(np.pi * s)
            u[:, 1] += lam[:, 1] / params.k_l
        ud = np.gradient(u, t, axis=0)
        z = np.hstack([q, qd, u])
        out[f"{name}.Z"] = z.T
        out[f"{name}.A"] = qdd.T
        out[f"{name}.W"] = ud.T
        out[f"{name}.S"] = np.full((2, m), 0.05)
        if name == "stance":
            out[f"{name}.L"] = lam.T
    return out


def _guess_from_gait(gait: Gait, opt: GaitOptions) -> dict[str, np.ndarray]:
    """Primal guess from a gait, resampled on this mesh (so any mesh can seed any other)."""
    out: dict[str, np.ndarray] = {
        "T": np.array([gait.durations["flight"], gait.durations["stance"]]),
        "v": np.array([gait.speed]),
        "Lambda": np.asarray(gait.info.get("impulse", [0.0, 0.1]), float),
    }
    x0 = gait.phases["flight"].q[0, 0]
    for name, n in (("flight", opt.n_flight), ("stance", opt.n_stance)):
        ph = gait.phases[name]
        ts = np.linspace(0.0, gait.durations[name], 2 * n + 1)
        tg = ph.t - ph.t[0]

        def res(a, tg=tg, ts=ts):
            return np.stack([np.interp(ts, tg, a[:, i]) for i in range(a.shape[1])], 1)

        q, qd, u = res(ph.q), res(ph.qd), res(ph.u)
        q[:, 0] -= x0
        out[f"{name}.Z"] = np.hstack([q, qd, u]).T
        out[f"{name}.A"] = res(ph.qdd).T
        out[f"{name}.W"] = res(ph.ud).T
        out[f"{name}.S"] = np.maximum(0.0, res(ph.tau) * res(ph.ud)).T
        if name == "stance":
            out[f"{name}.L"] = res(ph.lam).T
    return out


# -- solve ----------------------------------------------------------------------------------
@dataclass
class SolveReport:
    success: bool
    status: str
    iterations: int
    solve_time: float
    build_time: float
    warm: bool


def optimize_gait(
    params: RobotParams | None = None,
    speed: float = 0.0,
    *,
    objective: str = "energy",
    options: GaitOptions | None = None,
    initial: Gait | dict[str, np.ndarray] | None = None,
    raise_on_failure: bool = True,
) -> Gait:
    """Solve one stride at average `speed` (normalized, sqrt(g l0)) for `params`.

    `initial` is a previous gait (continuation; resampled onto this mesh) or a raw guess
    dict; without it a kinematic template is used (a cold start).
    Raises ParameterError for bad inputs and GaitOptimizationError if IPOPT fails (unless
    `raise_on_failure` is False: the gait is then returned with info["success"] False).
    """
    params = params if params is not None else RobotParams.reference()
    if not isinstance(params, RobotParams):
        raise ParameterError("params", params, "must be a monopod.RobotParams")
    if objective not in OBJECTIVES:
        raise ParameterError("objective", objective, f"must be one of {list(OBJECTIVES)}")
    opt = options if options is not None else GaitOptions()
    speed = check_range("speed", speed, 0.0, opt.speed_max, unit="sqrt(g l0) (normalized)")
    for f_ in ("n_flight", "n_stance"):
        if not isinstance(getattr(opt, f_), int) or getattr(opt, f_) < 4:
            raise ParameterError(f_, getattr(opt, f_), "must be an integer >= 4")
    check_range("clearance", opt.clearance, 0.0, 1.0, unit="l0")
    if opt.apex_height is not None:
        check_range("apex_height", opt.apex_height, 0.5, 3.0, unit="l0")
    if opt.friction_mu is not None:
        check_range("friction_mu", opt.friction_mu, 0.0, lo_open=True)
    prob, built = _problem(params, objective, opt)
    warm = initial is not None
    if initial is None:
        guess = heuristic_guess(params, speed, opt)
    elif isinstance(initial, Gait):
        guess = _guess_from_gait(initial, opt)
    else:
        guess = initial
    x0 = prob.pack(guess)
    x0 = np.clip(x0, prob.lbx, prob.ubx)
    args: dict[str, Any] = dict(x0=x0, p=speed, lbx=prob.lbx, ubx=prob.ubx,
                                lbg=prob.lbg, ubg=prob.ubg)
    t0 = time.perf_counter()
    sol = prob.solver(**args)
    solve_time = time.perf_counter() - t0
    st = prob.solver.stats()
    x = np.asarray(sol["x"]).ravel()
    report = SolveReport(
        success=bool(st["success"]), status=str(st["return_status"]),
        iterations=int(st["iter_count"]), solve_time=solve_time,
        build_time=prob.build_time if built else 0.0, warm=warm,
    )
    gait = _gait_from_solution(params, objective, opt, prob.unpack(x), report, speed)
    if not report.success and raise_on_failure:
        raise GaitOptimizationError(
            f"IPOPT did not converge at speed {speed:g}: {report.status} "
            f"after {report.iterations} iterations"
        )
    return gait


class GaitOptimizationError(MonopodError, RuntimeError):
    """IPOPT found no solution of the gait NLP."""


def _gait_from_solution(params: RobotParams, objective: str, opt: GaitOptions,
                        sol: dict[str, np.ndarray], report: SolveReport,
                        target_speed: float) -> Gait:
    robot = Monopod(params)
    Tf, Ts = (float(v) for v in sol["T"].ravel())
    speed = float(sol["v"].ravel()[0])
    if objective == "energy":
        speed = float(target_speed)  # equal to v up to IPOPT's tolerance; keep it exact
    phases: dict[str, PhaseSamples] = {}
    t0 = 0.0
    shift = 0.0  # the pitch gauge (module docstring): time-mean pitch of the stride
    if opt.level_body:
        for name, n, dur in (("flight", opt.n_flight, Tf), ("stance", opt.n_stance, Ts)):
            phi = sol[f"{name}.Z"][2]
            shift += dur / n / 6 * float(np.sum(phi[0:-1:2] + 4 * phi[1::2] + phi[2::2]))
        shift /= Tf + Ts
    for name, n, dur in (("flight", opt.n_flight, Tf), ("stance", opt.n_stance, Ts)):
        Z = sol[f"{name}.Z"].T
        m = 2 * n + 1
        q, qd, u = Z[:, 0:5].copy(), Z[:, 5:10].copy(), Z[:, 10:12].copy()
        q[:, 2] -= shift
        q[:, 3] += shift
        u[:, 0] += shift
        ud = sol[f"{name}.W"].T.copy()
        tau = np.array([robot.sea_torque(q[j], qd[j], u[j], ud[j]) for j in range(m)])
        lam = sol["stance.L"].T.copy() if name == "stance" else np.zeros((m, 2))
        phases[name] = PhaseSamples(
            t=t0 + np.linspace(0.0, dur, m), q=q, qd=qd, qdd=sol[f"{name}.A"].T.copy(),
            u=u, ud=ud, tau=tau, lam=lam,
        )
        t0 += dur
    gait = Gait(
        params=params.to_dict(), physics_hash=params.physics_hash(), speed=speed,
        period=Tf + Ts, durations={"flight": Tf, "stance": Ts}, phases=phases,
        objective=objective,
    )
    gait.cost = stride_costs(gait)
    # the com apex in flight (com is ballistic, so v_y,com is linear in t): Poincare section
    f = phases["flight"]
    vy0 = robot.linear_momentum(f.q[0], f.qd[0])[1] / params.total_mass
    gait.info = {
        "success": report.success, "status": report.status, "iterations": report.iterations,
        "solve_time_s": report.solve_time, "build_time_s": report.build_time,
        "warm_start": report.warm, "collocation": "hermite-simpson (separated), nodes+midpoints",
        "n_flight": opt.n_flight, "n_stance": opt.n_stance, "clearance": opt.clearance,
        "apex_height": opt.apex_height, "friction_mu": opt.friction_mu,
        "level_body": opt.level_body, "pitch_gauge_shift": shift,
        "td_speed": opt.td_speed, "smoothing": opt.smoothing,
        "impulse": [float(v) for v in sol["Lambda"].ravel()],
        "t_apex": float(vy0 / params.array()[8]),
    }
    if not 0.0 <= gait.info["t_apex"] < gait.durations["flight"]:
        raise GaitOptimizationError(
            f"the solution has no apex inside its flight (t_apex {gait.info['t_apex']:.4g}, "
            f"flight {gait.durations['flight']:.4g})")
    return gait
