"""Animated GIF of the hopper on its terrain: body, leg, springs, foot path."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

from ..errors import check_range  # noqa: E402
from ..model import Monopod  # noqa: E402
from ..simulator.result import SimulationResult, atomic_write  # noqa: E402


def _zigzag(a, b, n=8, width=0.04):
    """Points of a spring drawn as a zigzag from a to b."""
    a, b = np.asarray(a), np.asarray(b)
    d = b - a
    L = np.linalg.norm(d) + 1e-12
    e = d / L
    nrm = np.array([-e[1], e[0]])
    s = np.linspace(0, 1, 2 * n + 1)
    off = np.zeros_like(s)
    off[1:-1:2] = width
    off[2:-1:2] = -width
    return a + np.outer(s, d) + np.outer(off, nrm)


def animate(
    result: SimulationResult,
    path,
    *,
    fps: float = 25.0,
    speedup: float = 1.0,
    start_s: float = 0.0,
    end_s: float | None = None,
    window: float = 3.0,
) -> Path:
    """Write an animated GIF of the run (physical time x `speedup`)."""
    check_range("fps", fps, 1.0, 60.0, unit="frames/s")
    check_range("speedup", speedup, 0.01, 100.0)
    u = result.params.units
    t = result.t * u.time_s
    if t.size == 0:
        check_range("result duration", 0.0, 0.0, lo_open=True, unit="s")
    end_s = t[-1] if end_s is None else min(end_s, t[-1])
    check_range("start_s", start_s, 0.0, end_s, unit="s")
    frame_t = np.arange(start_s, end_s + 1e-12, speedup / fps)
    idx = np.clip(np.searchsorted(t, frame_t), 0, t.size - 1)
    m = Monopod(result.params)
    p = result.params
    q = result.q
    feet = np.array([m.foot(qq) for qq in q[idx]])
    ter = result.terrain

    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.set_aspect("equal")
    (ground,) = ax.plot([], [], color="saddlebrown", lw=1.5)
    (path_ln,) = ax.plot([], [], color="C2", lw=0.8, alpha=0.7, label="foot path")
    (body_ln,) = ax.plot([], [], color="k", lw=4, solid_capstyle="round")
    (thigh_ln,) = ax.plot([], [], color="C0", lw=5, solid_capstyle="round")
    (shank_ln,) = ax.plot([], [], color="C1", lw=3)
    (spring_ln,) = ax.plot([], [], color="0.4", lw=1)
    (hip_spring_ln,) = ax.plot([], [], color="0.4", lw=1)
    (foot_pt,) = ax.plot([], [], "o", color="C3", ms=4)
    txt = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("x [l0]")
    ax.set_ylabel("y [l0]")

    def draw(k):
        i = idx[k]
        x, y, phi, alpha, ll = q[i]
        g = phi + alpha
        e = np.array([np.sin(g), -np.cos(g)])
        hip = np.array([x, y])
        half = 0.35
        b = np.array([np.cos(phi), np.sin(phi)]) * half
        body_ln.set_data([x - b[0], x + b[0]], [y - b[1], y + b[1]])
        th_end = hip + 0.55 * e
        thigh_ln.set_data([hip[0], th_end[0]], [hip[1], th_end[1]])
        ft = hip + ll * e
        sh_top = ft - 0.45 * e
        shank_ln.set_data([sh_top[0], ft[0]], [sh_top[1], ft[1]])
        z = _zigzag(th_end, sh_top, n=6, width=0.035)
        spring_ln.set_data(z[:, 0], z[:, 1])
        # hip spring: arc from body to leg, its size showing the motor offset
        ang = np.linspace(-np.pi / 2 + phi + p.alpha0 + result.u[i, 0], -np.pi / 2 + g, 12)
        hip_spring_ln.set_data(x + 0.12 * np.cos(ang), y + 0.12 * np.sin(ang))
        foot_pt.set_data([ft[0]], [ft[1]])
        x0, x1 = x - window / 2, x + window / 2
        xx = np.linspace(x0, x1, 300)
        ground.set_data(xx, ter.height(xx))
        lo = max(0, k - 400)
        path_ln.set_data(feet[lo : k + 1, 0], feet[lo : k + 1, 1])
        zc = ter.height(x)
        ax.set_xlim(x0, x1)
        ax.set_ylim(zc - 0.3, zc + 1.8)
        st = "stance" if result.phase[i] else "flight"
        txt.set_text(
            f"t = {t[i]:5.2f} s  {st}  x' = {result.qd[i, 0] * u.factor('speed_cm'):5.1f} cm/s"
        )
        return body_ln, thigh_ln, shank_ln, spring_ln, foot_pt, ground, path_ln, txt

    anim = FuncAnimation(fig, draw, frames=len(frame_t), blit=False)
    path = Path(path)
    atomic_write(path, lambda tmp: anim.save(tmp, writer=PillowWriter(fps=fps), dpi=80))
    plt.close(fig)
    return path
