"""The figure of a scenario run: actual against desired coordinates, and its strides."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_write


def plot_scenario(run, path, *, window_s: float = 3.0) -> Path:
    """PNG: actual against desired q (pitch, hip angle, leg length, hip height) over the
    first `window_s` seconds (a fall: the last ones before it) and the steady state, with the
    per-stride speed and energy over the whole run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = run.result
    p = r.params
    u = p.units
    ts, deg, cm = u.time_s, u.factor("angle_deg"), u.factor("length_cm")
    d = run.decisions()
    t = r.t * ts
    qd_ = d["q_des"]
    terr = np.array([r.terrain.height(float(x)) for x in r.q[:, 0]])
    rows = [("pitch phi [deg]", r.q[:, 2] * deg, qd_[:, 2] * deg),
            ("hip angle alpha [deg]", r.q[:, 3] * deg, qd_[:, 3] * deg),
            ("leg length l [cm]", r.q[:, 4] * cm, qd_[:, 4] * cm),
            ("hip height above terrain [cm]", (r.q[:, 1] - terr) * cm,
             (qd_[:, 1] - (0.0 if run.scenario.open_loop else terr)) * cm)]
    # a plain policy tracks no reference: its dashed line is the paper's law's, replayed on
    # the policy's states, and says so
    c = run.summary.get("controller")
    plain = isinstance(c, dict) and (c.get("policy") or {}).get("mode") == "plain"
    des_label = "the paper's law's desired (the policy tracks none)" if plain else "desired"
    t_end = t[-1] if t.size else 0.0
    windows = [(0.0, min(window_s, t_end))]
    if t_end > 2 * window_s:
        windows.append((t_end - window_s, t_end))
    fig = plt.figure(figsize=(6.5 * len(windows), 11))
    grid = fig.add_gridspec(len(rows) + 1, len(windows))
    axs = np.array([[fig.add_subplot(grid[i, c]) for c in range(len(windows))]
                    for i in range(len(rows))])
    for c, (a, b) in enumerate(windows):
        sel = (t >= a) & (t <= b)
        for i, (name, act, des) in enumerate(rows):
            ax = axs[i, c]
            if i == 3 and not run.scenario.open_loop:
                ax.plot(t[sel], act[sel], lw=1.0, label="actual")
            else:
                ax.plot(t[sel], act[sel], lw=1.0, label="actual")
                ax.plot(t[sel], des[sel], lw=1.0, ls="--", label=des_label)
            st = r.phase[sel] == 1
            ax.fill_between(t[sel], 0, 1, where=st, color="0.9", lw=0,
                            transform=ax.get_xaxis_transform())
            ax.set_ylabel(name, fontsize=8)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(("start" if c == 0 else "end") + f" of the run ({a:.1f}-{b:.1f} s)",
                             fontsize=9)
                ax.legend(fontsize=7, loc="upper right")
    ax = fig.add_subplot(grid[len(rows), :])  # the whole run, under both windows
    strides = r.strides()
    if strides["duration"].size:
        ts0 = strides["t_start"] * ts
        h1 = ax.plot(ts0, strides["speed"] * u.factor("speed_cm"), ".", ms=3,
                     label="stride speed [cm/s]")
        vd = run.summary["desired_speed_cm_s"]
        h2 = [ax.axhline(vd, color="C3", lw=0.8, label="desired speed")]
        lo, hi = ax.get_ylim()  # the desired speed inside the frame, not on its edge
        pad = 0.05 * max(hi - lo, 1.0)
        ax.set_ylim(min(lo, vd - pad), max(hi, vd + pad))
        ax.set_ylabel("speed [cm/s]", fontsize=8)
        ax2 = ax.twinx()
        h3 = ax2.plot(ts0, strides["positive_work"] * u.energy_J, ".", color="C2", ms=2,
                      label="positive motor work per stride [J]")
        h4 = [ax2.axhline(run.summary["gait_energy_per_stride_J"], color="C2", lw=0.8, ls=":",
                          label="the gait's optimum [J]")]
        e_top = max(float(np.nanmax(strides["positive_work"])) * u.energy_J,
                    run.summary["gait_energy_per_stride_J"])
        ax2.set_ylim(0.0, 1.15 * e_top)
        ax2.set_ylabel("energy per stride [J]", fontsize=8)
        hs = h1 + h2 + h3 + h4
        ax.legend(hs, [h.get_label() for h in hs], fontsize=7, ncol=4, loc="lower center",
                  bbox_to_anchor=(0.5, 1.0), frameon=False)
    ax.set_xlabel("time [s] (whole run)")
    ax.grid(alpha=0.3)
    s = run.summary
    outcome = (f"FELL at {s['failure_time_s']:.2f} s ({s['failure']})" if s["fell"]
               else f"no fall in {s['duration_s']:.0f} s")
    kind = s.get("controller_kind", "paper")
    ctl = "" if kind == "paper" else f", controller {kind}"  # the paper's law unless named
    c = s.get("controller")
    if isinstance(c, dict) and c.get("action_rate_hz"):  # a policy's rate decides its gait
        lv = c.get("level_action_rate_hz")
        ctl += (f" (an action every {1000.0 / c['action_rate_hz']:.3g} ms"
                + (f", {1000.0 / lv:.3g} ms over level ground" if lv else "") + ")")
    fig.suptitle(f"scenario {s['scenario']} ({s['scenario_feature']}) on {s['terrain']}{ctl}: "
                 f"{outcome}; gait {s['gait']['family']} {s['gait']['speed_cm_s']:.1f} cm/s "
                 "(grey: stance)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    finally:
        plt.close(fig)
    return path
