"""`inner_njit`: @njit for the kernels that compiled code calls, not Python (issue 19).

numba gives every compiled function two entry points besides its own code: a CPython
wrapper (it unboxes each argument from a Python object: for the simulator's bundles, nested
named tuples of arrays, a long stretch of code) and a C wrapper. They are optimized and
emitted with the function's library at each compile, and called by no other kernel: without
them the first Gymnasium step compiled in about 15 % less CPU time
(docs/results.md "Cold start"). An inner kernel is compiled without them; called from
Python all the same (a test, a prompt), it goes through a small trampoline kernel compiled
at the first such call (not cached; slower, never wrong). Entry points that Python calls
for real (`simulate`'s loop, the public model functions) stay plain @njit.
"""

from __future__ import annotations

from numba import njit
from numba.core.registry import CPUDispatcher


class InnerDispatcher(CPUDispatcher):
    """A dispatcher compiled without wrappers; a call from Python goes through a trampoline
    (its wrapper-less code has no Python entry point)."""

    def __call__(self, *args):
        entry = self.__dict__.get("_python_entry")
        if entry is None:
            kernel = self
            entry = self._python_entry = njit(lambda *a: kernel(*a))
        return entry(*args)


def inner_njit(**options):
    """`njit(**options)` for a kernel that only compiled code calls (module docstring)."""

    def wrap(fn):
        disp = njit(no_cpython_wrapper=True, no_cfunc_wrapper=True, **options)(fn)
        if isinstance(disp, CPUDispatcher):  # not under NUMBA_DISABLE_JIT (a plain function)
            disp.__class__ = InnerDispatcher
        return disp

    return wrap
