"""The committed generated equations of motion are exactly what the sympy derivation gives."""

import numpy as np
import pytest

sympy = pytest.importorskip("sympy")

from monopod.model import derive  # noqa: E402


@pytest.mark.parametrize("target", ["numba", "casadi"])
def test_committed_generated_code_is_current(target):
    assert derive.TARGETS[target].read_text() == derive.generate(target), (
        f"{derive.TARGETS[target].name} is stale: run `python -m monopod.model.derive`"
    )


def test_generated_casadi_matches_numba_numerically():
    ca = pytest.importorskip("casadi")
    from monopod.model import _generated as gn
    from monopod.model import _generated_casadi as gc
    from monopod.params import RobotParams

    p = RobotParams.remy2011().array()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform([-1, 0.5, -1, -1, 0.6], [1, 2, 1, 1, 1.4])
        qd = rng.normal(size=5)
        M = np.empty((5, 5))
        gn.mass_matrix(q, p, M)
        np.testing.assert_allclose(np.array(ca.DM(gc.mass_matrix(q, p))), M, atol=1e-13)
        h = np.empty(5)
        gn.bias(q, qd, p, h)
        np.testing.assert_allclose(np.array(ca.DM(gc.bias(q, qd, p))).ravel(), h, atol=1e-13)
        j = np.empty(2)
        gn.contact_jacobian_dot_qd(q, qd, p, j)
        np.testing.assert_allclose(
            np.array(ca.DM(gc.contact_jacobian_dot_qd(q, qd, p))).ravel(), j, atol=1e-13
        )
