"""Time plots of a simulation result's main channels (SI units)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..simulator.result import SimulationResult, atomic_write  # noqa: E402


def _shade_stance(ax, t, phase):
    """Grey bands where the foot is on the ground."""
    on = np.flatnonzero(np.diff(np.r_[0, phase, 0]) == 1)
    off = np.flatnonzero(np.diff(np.r_[0, phase, 0]) == -1)
    for a, b in zip(on, off, strict=True):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color="0.9", lw=0)


def plot_result(result: SimulationResult, path, *, title: str | None = None) -> Path:
    """Write a PNG of body motion, joints, actuator torques, contact force and energy."""
    u = result.params.units
    t = result.t * u.time_s
    ph = result.phase
    fig, axs = plt.subplots(3, 2, figsize=(12, 8.5), sharex=True)
    cm = u.factor("length_cm")
    deg = u.factor("angle_deg")
    ax = axs[0, 0]
    ax.plot(t, result.q[:, 1] * cm, label="hip height y")
    ax.plot(t, result.q[:, 4] * cm, label="leg length l")
    ax.set_ylabel("cm")
    ax2 = ax.twinx()
    ax2.plot(t, result.qd[:, 0] * u.factor("speed_cm"), "C2", lw=0.8, label="x'")
    ax2.set_ylabel("forward speed x' [cm/s]", color="C2")
    ax = axs[0, 1]
    ax.plot(t, result.q[:, 2] * deg, label="body pitch phi")
    ax.plot(t, result.q[:, 3] * deg, label="hip angle alpha")
    ax.plot(t, (result.q[:, 2] + result.q[:, 3]) * deg, "--", lw=0.8, label="leg angle gamma")
    ax.set_ylabel("deg")
    ax = axs[1, 0]
    ax.plot(t, result.tau[:, 0] * u.torque_Nm, label="hip torque [N m]")
    ax.axhline(result.params.tau_alpha_max_Nm, color="C0", ls=":", lw=0.8)
    ax.axhline(-result.params.tau_alpha_max_Nm, color="C0", ls=":", lw=0.8)
    ax.set_ylabel("N m")
    ax2 = ax.twinx()
    ax2.plot(t, result.tau[:, 1] * u.force_N, "C1", lw=0.8)
    ax2.set_ylabel("leg force [N]", color="C1")
    ax = axs[1, 1]
    ax.plot(t, result.lam[:, 1] * u.force_N, label="normal")
    ax.plot(t, result.lam[:, 0] * u.force_N, label="tangential")
    ax.set_ylabel("contact force [N]")
    ax = axs[2, 0]
    ax.plot(t, result.energy * u.energy_J, label="mechanical (incl. springs)")
    ax.plot(t, result.positive_work.sum(axis=1) * u.energy_J, label="positive motor work")
    ax.set_ylabel("J")
    ax.set_xlabel("t [s]")
    ax = axs[2, 1]
    ax.plot(t, result.motor_power[:, 0] * u.factor("power"), label="hip motor")
    ax.plot(t, result.motor_power[:, 1] * u.factor("power"), label="leg motor")
    ax.set_ylabel("motor power [W]")
    ax.set_xlabel("t [s]")
    for ax in axs.flat:
        _shade_stance(ax, t, ph)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    s = result.summary()
    head = (
        title
        or f"{result.meta.get('controller', {}).get('name', '')} on {result.terrain.describe()}"
    )
    fall = f" - FELL at {s['failure_time_s']:.2f} s: {s['failure']}" if s["fell"] else ""
    fig.suptitle(
        f"{head}: {s['average_speed_cm_s']:.1f} cm/s, {s['strides']} strides{fall}  (grey: stance)",
        fontsize=11,
    )
    fig.tight_layout()
    path = Path(path)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path
