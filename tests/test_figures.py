"""Figures a reader does not stumble on (issue 8, item 8).

Nothing clipped (the title of a fall, axis labels of the GIF), both actuator limits drawn, every
line in a legend, long windows drawn as envelopes that keep their extremes, a --start/--end
window for plots, a GIF large enough to read.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.text import Text

from monopod import RobotParams, State, simulate, terrain
from monopod.cli import main
from monopod.control import raibert_hopper
from monopod.simulator import SimulationResult, core
from monopod.simulator.result import FAILURES

P = RobotParams.reference()


@pytest.fixture(scope="module")
def run():
    return simulate(P, terrain.Rough(sigma=0.03, seed=2), raibert_hopper(0.05), duration_s=4.0,
                    initial_state=State.apex(1.2, 0.05))


def _fell(r: SimulationResult) -> SimulationResult:
    """The same run, reported as a fall with the longest failure reason there is."""
    code = max(FAILURES, key=lambda k: len(FAILURES[k]))
    meta = dict(r.meta, failure_code=code, failure_time=r.end_time, failure=FAILURES[code])
    return SimulationResult(r.log, r.ev_t, r.ev_kind, r.ev_z, r.ev_info, r.final_state,
                            r.params, r.terrain, meta)


def _clipped_texts(fig) -> list[str]:
    """Texts drawn (partly) outside the canvas: the figure's tight box, which holds every
    drawn artist (tick labels in view, titles, legends), must lie inside the figure."""
    fig.canvas.draw()
    rnd = fig.canvas.get_renderer()
    tight, page = fig.get_tightbbox(rnd), fig.bbox_inches
    tol = 1.0 / fig.dpi  # one pixel
    if (tight.x0 >= page.x0 - tol and tight.y0 >= page.y0 - tol and tight.x1 <= page.x1 + tol
            and tight.y1 <= page.y1 + tol):
        return []
    box = fig.bbox
    out = []
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text().strip() and t.get_in_layout():
            e = t.get_window_extent(rnd)
            if e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1 or e.y0 < box.y0 - 1 or e.y1 > box.y1 + 1:
                out.append(t.get_text())
    return out or [f"tight box {tight} outside the page {page}"]


def _axes_by_ylabel(fig, label: str):
    return next(a for a in fig.axes if a.get_ylabel() == label)


def _hlines(ax) -> set[float]:
    return {float(ln.get_ydata()[0]) for ln in ax.get_lines()
            if len(set(np.asarray(ln.get_ydata(), float))) == 1}


def test_the_plot_of_a_fall_has_nothing_clipped_and_both_limits(run):
    from monopod.reporting.plots import result_figure

    fig = result_figure(_fell(run))
    try:
        title = fig._suptitle.get_text()
        assert "FELL" in title and FAILURES[max(FAILURES, key=lambda k: len(FAILURES[k]))][
            -20:] in title.replace("\n", " ")
        assert _clipped_texts(fig) == []
        assert _hlines(_axes_by_ylabel(fig, "hip torque [N m]")) >= {7.0, -7.0}
        assert _hlines(_axes_by_ylabel(fig, "leg force [N]")) >= {242.0, -242.0}
        labels = [t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().texts]
        assert any("forward speed" in x for x in labels)
        assert any("limit +-242 N" in x for x in labels) and any("+-7 N m" in x for x in labels)
        # every data line has a legend entry; unnamed lines are only the second (negative)
        # line of each pair of limits
        for ln in (ln for a in fig.axes for ln in a.get_lines()):
            if ln.get_label().startswith("_"):
                assert float(ln.get_ydata()[0]) in (-7.0, -242.0)
            else:
                assert ln.get_label() in labels
    finally:
        plt.close(fig)


def test_a_long_window_is_an_envelope_that_keeps_its_extremes():
    from monopod.reporting.plots import MAX_POINTS, result_figure

    r = simulate(P, terrain.Flat(), raibert_hopper(0.05), duration_s=40.0,
                 initial_state=State.apex(1.2, 0.05))
    assert r.log.shape[0] > 5 * MAX_POINTS
    fig = result_figure(r)
    try:
        ax = _axes_by_ylabel(fig, "leg force [N]")
        line = next(ln for ln in ax.get_lines() if ln.get_label() == "leg force")
        y = line.get_ydata()
        assert y.size <= MAX_POINTS
        f = r.tau[:, 1] * P.units.force_N
        assert y.max() == f.max() and y.min() == f.min()
        assert "(not shaded)" not in fig._suptitle.get_text()  # ~120 stance phases: shaded
    finally:
        plt.close(fig)


def test_plots_take_a_time_window(run, tmp_path, capsys):
    from monopod.reporting.plots import result_figure

    fig = result_figure(run, start_s=1.0, end_s=2.0)
    try:
        lo, hi = fig.axes[0].get_xlim()
        assert 1.0 <= lo < 1.01 and 1.99 < hi <= 2.0
        assert "shown 1.00 to 2.00 s" in fig._suptitle.get_text()
    finally:
        plt.close(fig)
    path = run.save(tmp_path / "r.npz")
    assert main(["plot", str(path), "--start", "1", "--end", "2"]) == 0
    assert (tmp_path / "r_1-2s.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["plot", str(path), "--start", "3", "--end", "2"]) == 2
    assert "--end" in capsys.readouterr().err
    out = tmp_path / "sim"
    assert main(["simulate", "--duration", "1", "--plot-start", "0.5", "--controller",
                 "passive", "--out", str(out)]) == 0
    assert (out / "plot.png").exists()


def test_the_gif_is_readable_and_its_labels_fit(run, tmp_path):
    from PIL import Image

    from monopod.reporting import animate
    from monopod.reporting.animation import Scene

    scene = Scene(run, end_s=1.0)
    try:
        w, h = scene.fig.canvas.get_width_height()
        assert (w, h) == (800, 450)
        scene.draw(scene.n_frames - 1)
        assert _clipped_texts(scene.fig) == []
    finally:
        plt.close(scene.fig)
    calls = []
    gif = animate(run, tmp_path / "a.gif", end_s=0.4, fps=10,
                  progress=lambda i, n: calls.append((i, n)))
    im = Image.open(gif)
    assert im.size == (800, 450) and im.n_frames == 5 == len(calls) and calls[-1] == (5, 5)
    assert im.info["duration"] == 100


def test_the_gait_plot_draws_both_limits_and_names_every_line():
    from monopod.gaits.library import load_library_gait
    from monopod.reporting.gait_plot import gait_figure

    fig = gait_figure(load_library_gait(14.5))
    try:
        assert _hlines(_axes_by_ylabel(fig, "leg force [N]")) >= {242.0, -242.0}
        assert _hlines(_axes_by_ylabel(fig, "hip torque [N m]")) >= {7.0, -7.0}
        labels = [t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().texts]
        assert "leg force" in labels and any("leg motor" in x for x in labels)
        assert _clipped_texts(fig) == []
    finally:
        plt.close(fig)


def test_stance_shading_marks_the_stance_ticks(run):
    from monopod.reporting.plots import result_figure

    fig = result_figure(run, end_s=2.0)
    try:
        ax = fig.axes[0]
        polys = [c for c in ax.collections if c.get_paths()]
        assert polys, "no stance shading"
        contact = run.window(0, 2.0).contact
        bands = sum(int(np.sum(np.diff(np.r_[0, contact == m]) == 1))
                    for m in (core.STICK, core.SLIDE))
        assert bands == sum(len(c.get_paths()) for c in polys)
    finally:
        plt.close(fig)


def test_sliding_is_shaded_apart_from_sticking():
    from monopod.reporting.plots import result_figure

    # a low friction coefficient on a slope: the foot slides in some stance phases
    ter = terrain.Slope(-8)
    r = simulate(P, ter, raibert_hopper(0.05), duration_s=2.0, friction=0.15,
                 initial_state=State.apex(1.2, 0.05, terrain=ter))
    assert np.any(r.contact == core.SLIDE)
    fig = result_figure(r)
    try:
        assert "pink: sliding" in fig._suptitle.get_text()
        colors = {tuple(np.round(c.get_facecolor()[0][:3], 3)) for c in fig.axes[0].collections}
        assert len(colors) == 2
    finally:
        plt.close(fig)


def test_titles_break_between_clauses():
    from monopod.reporting.plots import _wrap

    line = ("2.2 cm/s, 25 strides, FELL at 0.51 s: main body closer to the terrain than half "
            "the rest leg length; shown 0.00 to 0.51 s; grey: stance")
    lines = _wrap(line, 120).split("\n")
    assert lines == [line.split("; ")[0], "shown 0.00 to 0.51 s; grey: stance"]
    assert all(len(x) <= 60 for x in _wrap("x; " + "word " * 40 + "; end", 60).split("\n"))


def test_the_scenario_plot_shows_the_desired_speed_inside_its_frame(tmp_path, monkeypatch):
    """A run that settles onto its desired speed from above (scenario 5 tuned, flat ground)
    keeps the desired-speed line off the speed axis's edge, where the frame hid it."""
    from matplotlib.figure import Figure

    from monopod.reporting.scenario_plot import plot_scenario
    from monopod.scenarios import run_scenario

    figs = []
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda f, *a, **k: (figs.append(f),
                                                              save(f, *a, **k))[1])
    run = run_scenario(5, duration_s=10.0, controller="tuned")
    plot_scenario(run, tmp_path / "plot.png")
    ax = _axes_by_ylabel(figs[0], "speed [cm/s]")
    lo, hi = ax.get_ylim()
    vd = run.summary["desired_speed_cm_s"]  # (matplotlib's margin left it 1 % inside)
    assert lo + 0.03 * (hi - lo) < vd < hi - 0.03 * (hi - lo), (lo, vd, hi)
