"""Time plots of a simulation result's main channels (SI units)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..describe import controller_text, terrain_text  # noqa: E402
from ..errors import check_range  # noqa: E402
from ..io import atomic_write  # noqa: E402
from ..simulator import core  # noqa: E402
from ..simulator.result import SimulationResult  # noqa: E402

MAX_POINTS = 6000  # per line: beyond this a line is drawn as its min/max envelope
MAX_STANCE_BANDS = 400  # beyond this the stance shading would be a grey wall


def _envelope(t: np.ndarray, y: np.ndarray, n_max: int = MAX_POINTS):
    """(t, y) reduced to at most n_max points keeping each bin's min and max, so that a long
    window keeps its extremes (limit violations stay visible) at a bounded drawing cost."""
    n = t.size
    if n <= n_max:
        return t, y
    bins = n_max // 2
    starts = np.linspace(0, n, bins + 1).astype(np.int64)[:-1]
    lo = np.minimum.reduceat(y, starts)
    hi = np.maximum.reduceat(y, starts)
    ends = np.r_[starts[1:], n] - 1
    tt = np.empty(2 * bins)
    yy = np.empty(2 * bins)
    tt[0::2], tt[1::2] = t[starts], t[ends]
    yy[0::2], yy[1::2] = lo, hi
    return tt, yy


def _wrap(text: str, width: int) -> str:
    """Lines of at most `width` characters, broken after "; " where possible (a break inside
    "0.51 s" reads badly), inside a clause only when the clause alone is too long."""
    lines: list[str] = []
    for clause in text.split("; "):
        pieces = textwrap.wrap(clause, width) or [""]
        if lines and len(lines[-1]) + 2 + len(pieces[0]) <= width:
            lines[-1] += "; " + pieces.pop(0)
        lines.extend(pieces)
    return "\n".join(lines)


def _line(ax, t, y, *args, **kw):
    return ax.plot(*_envelope(t, y), *args, **kw)


def _shade_stance(ax, t: np.ndarray, contact: np.ndarray) -> None:
    """Bands where the foot is on the ground: grey while it sticks, pink while it slides
    (one artist per mode)."""
    for mode, color in ((core.STICK, "0.9"), (core.SLIDE, "#f6c9c9")):
        if np.any(contact == mode):
            ax.fill_between(t, 0, 1, where=contact == mode, step="post", color=color, lw=0,
                            transform=ax.get_xaxis_transform(), zorder=0)


def legend_above(ax, *more_axes) -> None:
    """One legend for an axes and its twins, above the axes: it never hides the data."""
    handles, labels = ax.get_legend_handles_labels()
    for other in more_axes:
        h, lab = other.get_legend_handles_labels()
        handles += h
        labels += lab
    ax.legend(handles, labels, fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.0),
              ncol=len(handles), frameon=False, borderaxespad=0.2, handlelength=1.6,
              columnspacing=1.2)


def plot_result(result: SimulationResult, path, *, title: str | None = None,
                start_s: float = 0.0, end_s: float | None = None) -> Path:
    """Write a PNG of body motion, joints, actuator efforts (with the robot's limits),
    contact force, energy, motor power and per-stride speed and energy between start_s and
    end_s [s] (default: the whole run). Returns the path."""
    fig = result_figure(result, title=title, start_s=start_s, end_s=end_s)
    path = Path(path)
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    finally:
        plt.close(fig)
    return path


def result_figure(result: SimulationResult, *, title: str | None = None, start_s: float = 0.0,
                  end_s: float | None = None) -> plt.Figure:
    """The figure `plot_result` saves (the caller closes it)."""
    u = result.params.units
    t_end = result.end_time * u.time_s
    check_range("start_s", start_s, 0.0, t_end, hi_open=True, unit="s")
    if end_s is not None:
        check_range("end_s", end_s, start_s, lo_open=True, unit="s")
    win = result.window(start_s, end_s)
    c = win.si()
    t = c["t [s]"]
    ph = win.phase
    p = result.params
    fig, axs = plt.subplots(4, 2, figsize=(13, 11.5), sharex=True, layout="constrained")

    ax = axs[0, 0]
    _line(ax, t, c["y [cm]"], label="hip height y")
    _line(ax, t, c["l [cm]"], label="leg length l")
    ax.set_ylabel("cm")
    ax2 = ax.twinx()
    _line(ax2, t, c["x' [cm/s]"], "C2", lw=0.8, label="forward speed x' (right axis)")
    ax2.set_ylabel("forward speed x' [cm/s]", color="C2")
    legend_above(ax, ax2)

    ax = axs[0, 1]
    _line(ax, t, c["phi [deg]"], label="body pitch phi")
    _line(ax, t, c["alpha [deg]"], label="hip angle alpha")
    _line(ax, t, c["phi [deg]"] + c["alpha [deg]"], "--", lw=0.8, label="leg angle gamma")
    ax.set_ylabel("deg")
    legend_above(ax)

    lim_h, lim_l = p.tau_alpha_max_Nm, p.tau_l_max_N
    for ax, key, lim, unit, name in ((axs[1, 0], "tau_alpha [N m]", lim_h, "N m", "hip torque"),
                                     (axs[1, 1], "tau_l [N]", lim_l, "N", "leg force")):
        _line(ax, t, c[key], "C0", label=name)
        for sign in (1, -1):
            ax.axhline(sign * lim, color="C3", ls="--", lw=1.0,
                       label=f"robot's limit +-{lim:g} {unit}" if sign > 0 else None)
        ax.set_ylabel(f"{name} [{unit}]")
        legend_above(ax)

    ax = axs[2, 0]
    _line(ax, t, c["lambda_n [N]"], label="normal")
    _line(ax, t, c["lambda_t [N]"], label="tangential")
    ax.set_ylabel("contact force on foot [N]")
    legend_above(ax)

    ax = axs[2, 1]
    _line(ax, t, c["motor power hip [W]"], label="hip motor")
    _line(ax, t, c["motor power leg [W]"], label="leg motor")
    ax.set_ylabel("motor power [W]")
    legend_above(ax)

    ax = axs[3, 0]
    _line(ax, t, c["energy [J]"], label="mechanical (kinetic + gravity + springs)")
    _line(ax, t, c["positive motor work [J]"], label="positive motor work, cumulative")
    ax.set_ylabel("J")
    ax.set_xlabel("t [s]")
    legend_above(ax)

    # per stride: readable however long the window (one point per stride, no bands)
    ax = axs[3, 1]
    st = result.strides()
    ts0 = st["t_start"] * u.time_s
    sel = (ts0 >= (t[0] if t.size else 0.0)) & (ts0 <= (t[-1] if t.size else 0.0))
    ax.plot(ts0[sel], st["speed"][sel] * u.factor("speed_cm"), ".", ms=4, color="C2",
            label="average speed of the stride")
    ax.set_ylabel("stride speed [cm/s]", color="C2")
    ax2 = ax.twinx()
    ax2.plot(ts0[sel], st["positive_work"][sel] * u.energy_J, ".", ms=4, color="C4",
             label="positive motor work of the stride (right axis)")
    ax2.set_ylabel("energy per stride [J]", color="C4")
    ax.set_xlabel("t [s] (stride start)")
    legend_above(ax, ax2)

    bands = int(np.sum(np.diff(np.r_[0, ph]) == 1))
    shaded = bands <= MAX_STANCE_BANDS
    for ax in axs.flat:
        if shaded and t.size:
            _shade_stance(ax, t, win.contact)
        ax.grid(alpha=0.3)
    if t.size:
        axs[0, 0].set_xlim(t[0], t[-1])

    s = result.summary()
    ctl = result.meta.get("controller", {})
    head = title or (f"{controller_text(ctl, u)} on {terrain_text(result.terrain, u)} "
                     f"({p.name} robot)")
    outcome = (f"FELL at {s['failure_time_s']:.2f} s: {s['failure']}" if s["fell"]
               else f"no fall in {s['duration_s']:.2f} s")
    shown = (f"shown {t[0]:.2f} to {t[-1]:.2f} s" if t.size else "no rows in the window")
    slid = bool(np.any(win.contact == core.SLIDE))
    note = (("grey: stance (stick), pink: sliding" if slid else "grey: stance") if shaded
            else f"{bands} stance phases in view (not shaded)")
    line2 = (f"{s['average_speed_cm_s']:.1f} cm/s, {s['strides']} strides, {outcome}; "
             f"{shown}; {note}")
    # wrap at what fits the figure's width at this font size, so nothing is clipped
    text = "\n".join(_wrap(x, 120) for x in (head, line2))
    fig.suptitle(text, fontsize=11)  # constrained layout makes room for it
    return fig
