"""The paper's Figs. 3, 4 and 5 drawn from a study directory's fig3.npz, fig4.npz and
fig5.parquet (SI units throughout: t in s, x, y, l in cm, phi, alpha in deg).

Each `figN_figure(...)` returns a matplotlib figure (the caller saves and closes it);
`save_png` writes one atomically.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io import atomic_write  # noqa: E402
from .plots import _wrap, legend_above  # noqa: E402

Q_ROWS = (  # (column of q, axis label) in the order the figures draw them
    (1, "hip height y [cm]"),
    (2, "body pitch phi [deg]"),
    (3, "hip angle alpha [deg]"),
    (4, "leg length l [cm]"),
    (0, "forward position x [cm]"),
)
FEATURES = {1: "open loop", 2: "pure feed-forward", 3: "+ feedback", 4: "+ trajectory modifier",
            5: "+ regulator"}  # Table I's feature row (scenarios.PRESETS)


def save_png(fig, path, dpi: int = 100) -> Path:
    """Write `fig` as a PNG atomically and close it: a 256-colour palette PNG (the figures
    have few colours; a third of the size of matplotlib's RGBA, so the page that embeds
    them is too)."""
    from PIL import Image

    path = Path(path)
    try:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    buf.seek(0)
    with Image.open(buf) as im:
        pal = im.convert("RGB").quantize(colors=256, method=Image.Quantize.FASTOCTREE,
                                         dither=Image.Dither.NONE)
    atomic_write(path, lambda tmp: pal.save(tmp, format="PNG", optimize=True))
    return path


def _outcome(end_s: float, failure: str) -> str:
    if failure:
        return f"fell at {end_s:.2f} s"
    return f"no fall in {end_s:.2f} s" if math.isfinite(end_s) else "no fall"


def fig3_figure(fig3: dict[int, dict], *, quick: bool = False) -> plt.Figure:
    """Fig. 3: scenarios 1-3, actual against desired q over time, one column each; a fall
    is marked where it happens and named in the column's title."""
    cols = sorted(fig3)
    fig, axs = plt.subplots(len(Q_ROWS), len(cols), figsize=(4.6 * len(cols) + 0.6, 11.0),
                            sharex="col", squeeze=False, layout="constrained")
    for c, s in enumerate(cols):
        d = fig3[s]
        t, q, qd = d["t"], d["q"], d["q_des"]
        for i, (j, label) in enumerate(Q_ROWS):
            ax = axs[i, c]
            ax.plot(t, q[:, j], lw=1.1, color="C0", label="actual")
            ax.plot(t, qd[:, j], lw=1.0, ls="--", color="C1", label="desired")
            if d["failure"]:
                ax.axvline(d["end_s"], color="C3", lw=1.0, ls=":", label="fall")
            if c == 0:
                ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axs[-1, c].set_xlabel("t [s]")
        head = f"scenario {s} ({FEATURES.get(s, '?')}): {_outcome(d['end_s'], d['failure'])}"
        sub = f"\n{_wrap(d['failure'], 48)}" if d["failure"] else "\n "
        axs[0, c].set_title(head + sub, fontsize=9, loc="left")
    # the column titles sit above the axes: one legend for the figure
    handles, labels = axs[0, 0].get_legend_handles_labels()
    for c in range(1, len(cols)):
        for h, lab in zip(*axs[0, c].get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="outside upper right", ncol=len(labels), fontsize=9,
               frameon=False)
    fig.suptitle("Fig. 3: actual against desired trajectories, scenarios 1-3 of Table I"
                 + (" (QUICK run)" if quick else ""), fontsize=11, x=0.02, ha="left")
    return fig


def fig4_figure(fig4: dict, *, quick: bool = False) -> plt.Figure:
    """Fig. 4: scenario 5 in steady state: energy and cost of transport per stride against
    the optimal gait's (top), actual against desired q over the steady window."""
    fig, axs = plt.subplots(3, 2, figsize=(12.5, 9.5), layout="constrained")
    ts, e, cot = fig4["stride_t_start"], fig4["stride_energy_J"], fig4["stride_cot"]
    g_e, g_cot = fig4["gait_energy_J"], fig4["gait_cot"]
    for ax, y, g, name, unit in ((axs[0, 0], e, g_e, "energy per stride [J]", " J"),
                                 (axs[0, 1], cot, g_cot, "COT per stride", "")):
        ax.plot(ts, y, "o", ms=3.5, color="C0", label="closed loop, each stride")
        if np.isfinite(y).any():
            ax.axhline(float(np.nanmean(y)), color="C0", lw=1.0,
                       label=f"closed-loop mean {np.nanmean(y):.3g}{unit}")
        if math.isfinite(g):
            ax.axhline(g, color="C2", lw=1.5, ls="--", label=f"optimal gait {g:.3g}{unit}")
        top = np.nanmax(np.r_[y, g][np.isfinite(np.r_[y, g])]) if np.isfinite(
            np.r_[y, g]).any() else 1.0
        ax.set_ylim(0.0, 1.2 * top)
        ax.set_ylabel(name)
        ax.set_xlabel("stride start t [s]")
        legend_above(ax)
    t, q, qd = fig4["t"], fig4["q"], fig4["q_des"]
    for ax, (j, label) in zip(axs[1:].flat, Q_ROWS[:4], strict=True):
        ax.plot(t, q[:, j], lw=1.1, color="C0", label="actual")
        ax.plot(t, qd[:, j], lw=1.0, ls="--", color="C1", label="desired")
        ax.set_ylabel(label)
        ax.set_xlabel("t [s]")
        legend_above(ax)
    for ax in axs.flat:
        ax.grid(alpha=0.3)
    e_mean = float(np.nanmean(e)) if np.isfinite(e).any() else math.nan
    rel = (f" ({100 * (e_mean / g_e - 1):+.0f} %)" if math.isfinite(e_mean) and g_e > 0
           else "")
    energy = (f"energy per stride {e_mean:.3f} J against the optimal gait's {g_e:.3f} J{rel}, "
              f"{e.size} strides of the second half" if math.isfinite(e_mean)
              else f"no stride in the second half (the optimal gait: {g_e:.3f} J per stride)")
    fig.suptitle(_wrap(
        f"Fig. 4: scenario 5 in steady state{' (QUICK run)' if quick else ''}: "
        f"{fig4['speed_cm_s']:.2f} cm/s (desired {fig4['desired_speed_cm_s']:.2f} cm/s); "
        f"{energy}; COT = positive motor work / (m0 g distance)", 110), fontsize=11)
    return fig


def fig5_figure(fig5: dict[str, np.ndarray], *, quick: bool = False) -> plt.Figure:
    """Fig. 5: the regulator: speed reached (blue, with +- the std of the per-stride speed
    over the second half of each run) against desired (red stars where the robot does not
    fall, grey crosses where it falls), over slopes; one panel per friction coefficient."""
    mus = sorted(set(np.round(fig5["friction_mu"], 9)))
    fig, axs = plt.subplots(1, len(mus), figsize=(6.2 * len(mus), 5.4), squeeze=False,
                            sharey=True, layout="constrained")
    v_all = np.r_[fig5["desired_speed_cm_s"], fig5["steady_speed_cm_s"]]
    v_all = v_all[np.isfinite(v_all)]
    for ax, mu in zip(axs[0], mus, strict=True):
        m = np.isclose(fig5["friction_mu"], mu)
        sl, vd = fig5["slope_deg"][m], fig5["desired_speed_cm_s"][m]
        vr, sd, fell = fig5["steady_speed_cm_s"][m], fig5["speed_std_cm_s"][m], fig5["fell"][m]
        ok = ~fell & np.isfinite(vr)
        ax.errorbar(vr[ok], sl[ok], xerr=np.nan_to_num(sd[ok]), fmt="o", mfc="none", ms=13,
                    mew=1.5, color="C0", capsize=4,
                    label="reached (second half), ± std of the stride speeds")
        ax.plot(vd[ok], sl[ok], "*", ms=8, color="C3", label="desired, stable", zorder=3)
        if np.any(fell):
            ax.plot(vd[fell], sl[fell], "x", ms=8, color="0.4", label="desired, fell")
        ax.set_title(f"friction μ = {mu:g}: {int(ok.sum())} of {ok.size} points stable",
                     fontsize=10)
        ax.set_xlabel("average forward speed [cm/s]")
        ax.grid(alpha=0.3)
        if v_all.size:
            pad = 0.08 * (v_all.max() - v_all.min() + 1.0)
            ax.set_xlim(v_all.min() - pad, v_all.max() + pad)
        ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.07), ncol=2,
                  frameon=False)
    axs[0, 0].set_ylabel("slope [deg] (positive uphill)")
    sls = np.unique(fig5["slope_deg"])
    if sls.size:
        pad = max(1.0, 0.1 * (sls.max() - sls.min()))
        axs[0, 0].set_ylim(sls.min() - pad, sls.max() + pad)
    fig.suptitle("Fig. 5: the speed regulator (scenario 5) over slopes"
                 + (" (QUICK run)" if quick else ""), fontsize=11)
    return fig
