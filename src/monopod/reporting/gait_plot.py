"""One stride of a gait as a PNG, in SI: joint coordinates, actuator efforts with their
limits, motor positions, energies."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io import atomic_write  # noqa: E402
from .plots import legend_above  # noqa: E402


def plot_gait(gait, path, *, title: str | None = None) -> Path:
    """PNG of one stride of `gait` in SI: joint coordinates q, actuator efforts with the
    robot's limits, motor positions u, and the energies (mechanical, springs, cumulative
    positive motor work). Returns the path."""
    fig = gait_figure(gait, title=title)
    path = Path(path)
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)
    return path


def gait_figure(gait, *, title: str | None = None) -> plt.Figure:
    """The figure `plot_gait` saves (the caller closes it)."""
    from ..model import Monopod

    prm = gait.robot_params
    u_ = prm.units
    robot = Monopod(prm)
    fl, st = gait.phases["flight"], gait.phases["stance"]
    cat = lambda ch: np.concatenate([getattr(fl, ch), getattr(st, ch)])  # noqa: E731
    t = cat("t")
    q, qd, u, ud, tau = cat("q"), cat("qd"), cat("u"), cat("ud"), cat("tau")
    ts, cm, deg = u_.time_s, u_.factor("length_cm"), u_.factor("angle_deg")
    tt = t * ts
    P = np.maximum(tau * ud, 0.0)
    wpos = np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]).sum(axis=1)
                                            * np.diff(t))])
    ke = np.array([robot.kinetic_energy(a, b) for a, b in zip(q, qd, strict=True)])
    pe = np.array([robot.potential_energy(a) for a in q])
    se = np.array([robot.spring_energy(a, b).sum() for a, b in zip(q, u, strict=True)])
    fig, axs = plt.subplots(3, 2, figsize=(12, 9.5), sharex=True, layout="constrained")
    ax = axs[0, 0]
    ax.plot(tt, (q[:, 0] - q[0, 0]) * cm, label="x - x(0)")
    ax.plot(tt, q[:, 1] * cm, label="hip height y")
    ax.plot(tt, q[:, 4] * cm, "--", label="leg length l")
    ax.set_ylabel("cm")
    legend_above(ax)
    ax = axs[0, 1]
    ax.plot(tt, q[:, 2] * deg, "C3", label="body pitch phi")
    ax.plot(tt, q[:, 3] * deg, "C4", label="hip angle alpha")
    ax.set_ylabel("deg")
    legend_above(ax)
    for ax, j, lim, unit, name, f in (
        (axs[1, 0], 0, prm.tau_alpha_max_Nm, "N m", "hip torque", u_.torque_Nm),
        (axs[1, 1], 1, prm.tau_l_max_N, "N", "leg force", u_.force_N),
    ):
        ax.plot(tt, tau[:, j] * f, "C0", label=name)
        for s in (1, -1):
            ax.axhline(s * lim, color="C3", ls="--", lw=1.0,
                       label=f"robot's limit +-{lim:g} {unit}" if s > 0 else None)
        ax.set_ylabel(f"{name} [{unit}]")
        legend_above(ax)
    ax = axs[2, 0]
    ax.plot(tt, u[:, 0] * deg, label="hip motor u_alpha [deg]")
    ax.set_ylabel("hip motor [deg]", color="C0")
    ax2 = ax.twinx()
    ax2.plot(tt, u[:, 1] * cm, "C1", label="leg motor u_l [cm] (right axis)")
    ax2.set_ylabel("leg motor u_l [cm]", color="C1")
    legend_above(ax, ax2)
    ax.set_xlabel("stride time from lift-off [s]")
    ax = axs[2, 1]
    eJ = u_.energy_J
    ax.plot(tt, (ke + pe + se) * eJ, label="mechanical (kinetic + gravity + springs)")
    ax.plot(tt, se * eJ, label="springs")
    ax.plot(tt, wpos * eJ, label="positive motor work, cumulative")
    ax.set_ylabel("J")
    legend_above(ax)
    ax.set_xlabel("stride time from lift-off [s]")
    tf = gait.durations["flight"] * ts
    for ax in axs.flat:
        ax.axvspan(tf, tt[-1], color="0.9", lw=0, zorder=0)
        ax.grid(alpha=0.3)
    head = title or f"{gait.objective}-optimal gait ({prm.name} robot)"
    fig.suptitle(f"{head}: {gait.speed_cm_s:.2f} cm/s, period {gait.period * ts:.3f} s, "
                 f"{gait.work_positive_J:.3f} J/stride (grey: stance)", fontsize=11)
    return fig
