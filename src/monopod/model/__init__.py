"""The monopod's rigid-body model (docs/model.md), normalized units, numpy in and out.

`Monopod` is the convenient, checked face of the compiled kernels in `dynamics` and the
generated equations of motion; the simulator and controllers call those kernels directly.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..params import RobotParams
from . import _generated as gen
from . import dynamics as dyn

__all__ = ["Monopod"]


def _vec(name: str, v, n: int) -> np.ndarray:
    a = np.ascontiguousarray(v, dtype=np.float64)
    if a.shape != (n,):
        raise ParameterError(name, getattr(v, "shape", v), f"must be a vector of length {n}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, v, "must be finite")
    return a


class Monopod:
    """Equations of motion M(q) q'' + h(q, q') = S^T tau + Jc^T lambda of the planar monopod.

    q = [x, y, phi, alpha, l] (hip position, body pitch, hip angle, leg length).
    """

    nq = 5

    def __init__(self, params: RobotParams | None = None) -> None:
        self.params = params if params is not None else RobotParams.reference()
        if not isinstance(self.params, RobotParams):
            raise ParameterError("params", params, "must be a monopod.RobotParams")
        self.p = self.params.array()

    # -- rigid body terms -------------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        out = np.empty((5, 5))
        gen.mass_matrix(_vec("q", q, 5), self.p, out)
        return out

    def bias(self, q, qd) -> np.ndarray:
        """h = Coriolis + centrifugal + gravity."""
        out = np.empty(5)
        gen.bias(_vec("q", q, 5), _vec("qd", qd, 5), self.p, out)
        return out

    def foot(self, q) -> np.ndarray:
        out = np.empty(2)
        gen.foot(_vec("q", q, 5), self.p, out)
        return out

    def contact_jacobian(self, q) -> np.ndarray:
        out = np.empty((2, 5))
        gen.contact_jacobian(_vec("q", q, 5), self.p, out)
        return out

    def contact_jacobian_dot_qd(self, q, qd) -> np.ndarray:
        out = np.empty(2)
        gen.contact_jacobian_dot_qd(_vec("q", q, 5), _vec("qd", qd, 5), self.p, out)
        return out

    # -- energies and momenta ---------------------------------------------------------------
    def kinetic_energy(self, q, qd) -> float:
        return float(gen.kinetic_energy(_vec("q", q, 5), _vec("qd", qd, 5), self.p))

    def potential_energy(self, q) -> float:
        return float(gen.potential_energy(_vec("q", q, 5), self.p))

    def energy(self, q, qd) -> float:
        """Kinetic + gravitational energy (springs excluded)."""
        return self.kinetic_energy(q, qd) + self.potential_energy(q)

    def spring_energy(self, q, u) -> np.ndarray:
        """Energy stored in the [hip, leg] series springs for motor positions u."""
        out = np.empty(2)
        dyn.spring_energies(_vec("q", q, 5), _vec("u", u, 2), self.p, out)
        return out

    def com(self, q) -> np.ndarray:
        out = np.empty(2)
        gen.com(_vec("q", q, 5), self.p, out)
        return out

    def linear_momentum(self, q, qd) -> np.ndarray:
        out = np.empty(2)
        gen.com_velocity(_vec("q", q, 5), _vec("qd", qd, 5), self.p, out)
        return self.params.total_mass * out

    def angular_momentum(self, q, qd) -> float:
        """Angular momentum about the total centre of mass (counter-clockwise positive)."""
        return float(gen.angular_momentum_com(_vec("q", q, 5), _vec("qd", qd, 5), self.p))

    # -- actuators --------------------------------------------------------------------------
    def sea_torque(self, q, qd, u, ud) -> np.ndarray:
        """[tau_alpha, tau_l] of the series elastic actuators at motor state (u, u')."""
        out = np.empty(2)
        dyn.sea_torque(
            _vec("q", q, 5), _vec("qd", qd, 5), _vec("u", u, 2), _vec("ud", ud, 2), self.p, out
        )
        return out

    def motor_power(self, q, qd, u, ud) -> np.ndarray:
        return self.sea_torque(q, qd, u, ud) * _vec("ud", ud, 2)

    # -- dynamics ---------------------------------------------------------------------------
    def forward_dynamics(self, q, qd, tau, stance: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(q'', lambda): flight (lambda = 0) or stance with the foot pinned."""
        qdd = np.empty(5)
        lam = np.empty(2)
        ok = dyn.forward_dynamics(
            _vec("q", q, 5), _vec("qd", qd, 5), _vec("tau", tau, 2), self.p, bool(stance), qdd, lam
        )
        if not ok:
            raise ParameterError("q", q, "gives a mass matrix that is not positive definite")
        return qdd, lam

    def impact_map(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """(q'+, impulse) of a fully plastic touch-down of the foot."""
        out = np.empty(5)
        imp = np.empty(2)
        dyn.contact_projection(_vec("q", q, 5), _vec("qd", qd, 5), self.p, out, imp)
        return out, imp
