"""Animated GIF of the hopper on its terrain: body, leg, springs, foot path (axes in cm)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from ..describe import controller_text, terrain_text  # noqa: E402
from ..errors import check_range  # noqa: E402
from ..io import atomic_write  # noqa: E402
from ..model import Monopod  # noqa: E402
from ..simulator import core  # noqa: E402
from ..simulator.result import SimulationResult  # noqa: E402

FIGSIZE_IN = (8.0, 4.5)
DPI = 100  # 800 x 450 pixels
HEIGHT_L0 = 2.1  # visible height [l0]: 0.3 below the terrain under the hip, 1.8 above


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


# the drawing's proportions [l0]: half the body, thigh and shank lengths, hip spring radius
BODY_HALF = 0.35
THIGH = 0.55
SHANK = 0.45
HIP_SPRING_R = 0.12


def hopper_pose(q, u, alpha0: float) -> dict[str, np.ndarray]:
    """The drawing of the hopper at one state, in l0 (world frame): the body's two ends,
    the thigh (hip to its end), the shank (its top to the foot), the leg spring between
    them as a zigzag, the hip spring as an arc from the motor's angle to the leg's (its
    size showing the motor offset), the hip and the foot. The GIF (`Scene`) and the
    report's browser animation both draw this."""
    x, y, phi, alpha, ll = (float(v) for v in q[:5])
    g = phi + alpha
    e = np.array([np.sin(g), -np.cos(g)])
    hip = np.array([x, y])
    b = np.array([np.cos(phi), np.sin(phi)]) * BODY_HALF
    th_end = hip + THIGH * e
    ft = hip + ll * e
    sh_top = ft - SHANK * e
    ang = np.linspace(-np.pi / 2 + phi + alpha0 + float(u[0]), -np.pi / 2 + g, 12)
    return {
        "hip": hip,
        "body": np.array([hip - b, hip + b]),
        "thigh": np.array([hip, th_end]),
        "shank": np.array([sh_top, ft]),
        "leg_spring": _zigzag(th_end, sh_top, n=6, width=0.035),
        "hip_spring": np.column_stack([x + HIP_SPRING_R * np.cos(ang),
                                       y + HIP_SPRING_R * np.sin(ang)]),
        "foot": ft,
    }


def frame_count(start_s: float, end_s: float, fps: float, speedup: float) -> int:
    """Frames of an animation from start_s to end_s [s] of motion."""
    return int(np.arange(start_s, end_s + 1e-12, speedup / fps).size)


class Stage:
    """The drawing of `monopod animate`: the figure (800 x 450, axes in cm), its artists and
    `pose(...)`, which draws the hopper in one state (used frame by frame by `Scene` and per
    `render()` by the Gymnasium environment, `monopod.envs`)."""

    def __init__(self, params, terrain, title: str, *, window: float = 4.2) -> None:
        u = params.units
        self.params, self.terrain, self.window = params, terrain, window
        self.units, self.cm = u, u.factor("length_cm")
        cm = self.cm
        fig, ax = plt.subplots(figsize=FIGSIZE_IN, dpi=DPI)
        ax.set_aspect("equal")
        (self.ground,) = ax.plot([], [], color="saddlebrown", lw=1.5, label="terrain")
        (self.path_ln,) = ax.plot([], [], color="C2", lw=0.8, alpha=0.7, label="foot path")
        (self.body_ln,) = ax.plot([], [], color="k", lw=4, solid_capstyle="round")
        (self.thigh_ln,) = ax.plot([], [], color="C0", lw=5, solid_capstyle="round")
        (self.shank_ln,) = ax.plot([], [], color="C1", lw=3)
        (self.spring_ln,) = ax.plot([], [], color="0.4", lw=1)
        (self.hip_spring_ln,) = ax.plot([], [], color="0.4", lw=1)
        (self.foot_pt,) = ax.plot([], [], "o", color="C3", ms=4)
        self.txt = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=9,
                           family="monospace")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel("x [cm]")
        ax.set_ylabel("y [cm]")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.25)
        # lay out once, with limits of the size every frame has (a layout engine would redo it
        # for each frame, several times slower)
        ax.set_xlim(0.0, window * cm)
        ax.set_ylim(-0.3 * cm, (HEIGHT_L0 - 0.3) * cm)
        fig.tight_layout()
        self.fig, self.ax = fig, ax

    def pose(self, q, u, xd: float, contact: int, t_s: float, feet_cm: np.ndarray) -> tuple:
        """Draw the hopper at q (normalized), motor positions u, forward speed xd
        (normalized), contact mode (0 flight, 1 stick, 2 slide) at time t_s [s], with the
        foot path `feet_cm` (k x 2, cm); returns the artists."""
        cm, p, window, ter = self.cm, self.params, self.window, self.terrain
        x = float(q[0])
        g = hopper_pose(q, u, p.alpha0)
        for ln, key in ((self.body_ln, "body"), (self.thigh_ln, "thigh"),
                        (self.shank_ln, "shank"), (self.spring_ln, "leg_spring"),
                        (self.hip_spring_ln, "hip_spring")):
            ln.set_data(g[key][:, 0] * cm, g[key][:, 1] * cm)
        ft = g["foot"]
        self.foot_pt.set_data([ft[0] * cm], [ft[1] * cm])
        x0, x1 = x - window / 2, x + window / 2
        xx = np.linspace(x0, x1, 300)
        self.ground.set_data(xx * cm, ter.height(xx) * cm)
        self.path_ln.set_data(feet_cm[:, 0], feet_cm[:, 1])
        zc = ter.height(x)
        self.ax.set_xlim(x0 * cm, x1 * cm)
        self.ax.set_ylim((zc - 0.3) * cm, (zc - 0.3 + HEIGHT_L0) * cm)
        st = core.CONTACT_MODES[int(contact)]  # flight, stick or slide
        v = xd * self.units.factor("speed_cm")
        self.txt.set_text(f"t = {t_s:6.2f} s  {st:6s}  x' = {v:6.1f} cm/s")
        return (self.body_ln, self.thigh_ln, self.shank_ln, self.spring_ln, self.foot_pt,
                self.ground, self.path_ln, self.txt)

    def rgb(self) -> np.ndarray:
        """The figure as drawn, an (450, 800, 3) uint8 image."""
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        plt.close(self.fig)


class Scene:
    """The animation's figure and its per-frame update `draw(k)` (axes in cm)."""

    def __init__(self, result: SimulationResult, *, fps: float = 25.0, speedup: float = 1.0,
                 start_s: float = 0.0, end_s: float | None = None, window: float = 4.2
                 ) -> None:
        check_range("fps", fps, 1.0, 60.0, unit="frames/s")
        check_range("speedup", speedup, 0.01, 100.0)
        u = result.params.units
        cm = u.factor("length_cm")
        t = result.t * u.time_s
        if t.size == 0:
            check_range("result duration", 0.0, 0.0, lo_open=True, unit="s")
        end_s = t[-1] if end_s is None else min(end_s, t[-1])
        check_range("start_s", start_s, 0.0, end_s, unit="s")
        frame_t = np.arange(start_s, end_s + 1e-12, speedup / fps)
        idx = np.clip(np.searchsorted(t, frame_t), 0, t.size - 1)
        m = Monopod(result.params)
        q = result.q
        contact = result.contact
        feet = np.array([m.foot(qq) for qq in q[idx]]) * cm
        ctl = controller_text(result.meta.get("controller", {}), u)
        stage = Stage(result.params, result.terrain,
                      f"{ctl} on {terrain_text(result.terrain, u)}", window=window)

        def draw(k):
            i = idx[k]
            lo = max(0, k - 400)
            return stage.pose(q[i], result.u[i], result.qd[i, 0], int(contact[i]), t[i],
                              feet[lo : k + 1])

        self.stage = stage
        self.fig, self.ax, self.draw, self.n_frames = stage.fig, stage.ax, draw, len(frame_t)
        self.frame_t = frame_t


def animate(
    result: SimulationResult,
    path,
    *,
    fps: float = 25.0,
    speedup: float = 1.0,
    start_s: float = 0.0,
    end_s: float | None = None,
    window: float = 4.2,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write an animated GIF of the run between start_s and end_s [s] (physical time x
    `speedup`), following the robot over `window` leg lengths of terrain (the default fills
    the frame at equal scales).

    progress(i, n) is called after each frame is drawn (e.g. to advance a progress bar).
    """
    scene = Scene(result, fps=fps, speedup=speedup, start_s=start_s, end_s=end_s,
                  window=window)
    fig, draw, n = scene.fig, scene.draw, scene.n_frames
    # one draw per frame, each frame palettized (FuncAnimation + PillowWriter
    # draws every frame three times and keeps them as RGBA: 3x slower, 4x the memory)
    frames: list[Image.Image] = []
    try:
        for k in range(n):
            draw(k)
            fig.canvas.draw()
            rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
            frames.append(rgb.quantize(colors=255, method=Image.Quantize.FASTOCTREE,
                                       dither=Image.Dither.NONE))
            if progress is not None:
                progress(k + 1, n)
    finally:
        plt.close(fig)
    path = Path(path)
    atomic_write(path, lambda tmp: frames[0].save(
        tmp, format="GIF", save_all=True, append_images=frames[1:],
        duration=round(1000.0 / fps), loop=0))
    return path
