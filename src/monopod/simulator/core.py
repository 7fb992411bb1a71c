"""Compiled hybrid flight/stick/slide integrator (numba). Normalized units throughout.

One control interval at a time: the controller's command is held (zero-order hold) while an
adaptive Dormand-Prince 5(4) integrator advances the state in the current contact mode
(layout.FLIGHT, STICK, SLIDE; the mode's flow in `contact.contact_dynamics`). Each mode
watches its own event functions (layout.EV_*): flight the touch-down gap and the apex;
stick the two edges of the friction cone; slide the normal force, the tangential velocity
and the segment's end; every mode the falls. Events are located by Illinois root finding on
the integrator's own step (bracket 1e-13 in time; events are then exact on the numerical
solution, which follows the true one to the tolerance). At each event the new mode is the
one the contact complementarity problem admits (`contact.settle`); impacts are plastic with
Coulomb friction (`contact.plastic_impact`). In contact, every accepted step is projected
back onto the active constraint (the pin, or the segment's line), so drift stays at
round-off.

State vector z (layout.STATE): q[5], q'[5], u[2] (motor positions), then integrated
accounts (positive motor work per joint, net motor work per joint, joint work, damper
dissipation, impact losses, friction dissipation, slip distance, time sliding). Net work,
joint work and dissipations are smooth and balance the energy to the integrator's
tolerance; positive work integrates max(0, P), whose kinks are not stepped to, so it is
accurate to ~1e-6 relative.

This module gathers the compiled pieces under one name: `integrator` (the flow of each
contact mode, one Dormand-Prince step), `events` (each mode's event functions, their root
location), `transitions` (one jump per event: touch-down, vertex, stick/slide/lift-off,
falls; the event log), `loop` (the control tick, one control interval, the log row, the
run state at a start).
"""

from __future__ import annotations

from pathlib import Path

from .. import _jitcache
from ..params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0  # noqa: F401
from . import loop as _loop
from .contact import actuator  # noqa: F401 - part of core's interface
from .events import TD_TOL, contact_force, event_values  # noqa: F401
from .integrator import (  # noqa: F401
    dopri_step,
    error_norm,
    mode_scratch,
    rhs_flat,
    workspace,
)
from .layout import *  # noqa: F403 - the layouts are part of this module's interface
from .loop import (  # noqa: F401
    CONTROLLER_SIG,
    EV_MARGIN,
    MAX_EVENTS_PER_TICK,
    STATUS_GROW,
    STATUS_OK,
    KernelAddress,
    advance_interval,
    apply_command,
    log_energies,
    log_row,
    reset_run_state,
    run_chunk,
)
from .transitions import place_stance  # noqa: F401

# what links the loop (the environment's batch step) depends on everything the loop reaches
_jitcache.guard(__file__, _loop.__file__, *_jitcache.GUARDS[str(Path(_loop.__file__).resolve())])
