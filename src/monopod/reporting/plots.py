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
    c = result.si()
    t = c["t [s]"]
    ph = result.phase
    fig, axs = plt.subplots(3, 2, figsize=(12, 8.5), sharex=True)
    ax = axs[0, 0]
    ax.plot(t, c["y [cm]"], label="hip height y")
    ax.plot(t, c["l [cm]"], label="leg length l")
    ax.set_ylabel("cm")
    ax2 = ax.twinx()
    ax2.plot(t, c["x' [cm/s]"], "C2", lw=0.8, label="x'")
    ax2.set_ylabel("forward speed x' [cm/s]", color="C2")
    ax = axs[0, 1]
    ax.plot(t, c["phi [deg]"], label="body pitch phi")
    ax.plot(t, c["alpha [deg]"], label="hip angle alpha")
    ax.plot(t, c["phi [deg]"] + c["alpha [deg]"], "--", lw=0.8, label="leg angle gamma")
    ax.set_ylabel("deg")
    ax = axs[1, 0]
    ax.plot(t, c["tau_alpha [N m]"], label="hip torque [N m]")
    for sign in (1, -1):
        ax.axhline(sign * result.params.tau_alpha_max_Nm, color="C0", ls=":", lw=0.8)
    ax.set_ylabel("N m")
    ax2 = ax.twinx()
    ax2.plot(t, c["tau_l [N]"], "C1", lw=0.8)
    ax2.set_ylabel("leg force [N]", color="C1")
    ax = axs[1, 1]
    ax.plot(t, c["lambda_n [N]"], label="normal")
    ax.plot(t, c["lambda_t [N]"], label="tangential")
    ax.set_ylabel("contact force [N]")
    ax = axs[2, 0]
    ax.plot(t, c["energy [J]"], label="mechanical (incl. springs)")
    ax.plot(t, c["positive motor work [J]"], label="positive motor work")
    ax.set_ylabel("J")
    ax.set_xlabel("t [s]")
    ax = axs[2, 1]
    ax.plot(t, c["motor power hip [W]"], label="hip motor")
    ax.plot(t, c["motor power leg [W]"], label="leg motor")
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
