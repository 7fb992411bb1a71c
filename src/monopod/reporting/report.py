"""`monopod report`: one self-contained HTML page of a study directory, with its figures.

`write_report(study_dir, out=None)` reads a study (`reporting.study.load_study`: the format is
in docs/file-formats.md, "Study directory") and renders whatever of it exists into
``out`` (default ``STUDY/report/``):

- ``report.html``: the study's identity and rules, Table I (measured cells beside the
  paper's, at each friction coefficient), Figs. 3, 4 and 5, the robustness thresholds, the
  runs table (aggregates; every row only for small studies) and an animation of the hopper
  on its terrain that plays in the browser (a <canvas> drawn by inline JavaScript from frame
  data embedded as JSON, with play/pause, a seek bar and a time readout in s). Inline CSS,
  JS and base64 PNGs: the page needs no network and no other file.
- ``fig3.png``, ``fig4.png``, ``fig5.png``: the figures, as in the page;
- ``hopper.gif``: the animated GIF of the same run (`reporting.animation`, the drawing of
  `monopod animate`).

Writing is atomic for the report as a whole: everything is rendered into a temporary folder
beside ``out`` and moved into place only when complete (report.html last), so a failure
leaves the previous report, or none, never half of one; files of other names in ``out``
are left alone. All text is SI.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import shutil
import tempfile
from collections import Counter
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import check_range
from ..experiments.runner import SUMMARY_COLUMNS
from ..io import atomic_write, check_output_dir
from .study import TABLE1_KEYS, Study, load_study

REPORT_FILES = ("report.html", "fig3.png", "fig4.png", "fig5.png", "hopper.gif")
MAX_ROWS = 200  # a runs table up to this many rows is shown whole; beyond, aggregates only
MAX_GROUP_VALUES = 40  # values of one swept parameter listed in its aggregate table
ANIM_FPS = 25.0
RUN_METRICS = (  # (column, what it is, unit) of runs.parquet summarized in the report
    ("end_time_s", "end of the run", "s"),
    ("strides", "strides", "-"),
    ("steady_speed_cm_s", "speed, second half", "cm/s"),
    ("speed_std_cm_s", "stride-speed std, second half", "cm/s"),
    ("energy_per_stride_J", "energy per stride", "J"),
    ("steady_energy_per_stride_J", "energy per stride, second half", "J"),
    ("cot", "cost of transport", "-"),
    ("max_friction_ratio", "largest friction ratio (against the cone that applies)", "-"),
    ("landings_outside_cone_pct", "touch-downs on faces steeper than the friction cone", "%"),
    ("wall_s", "wall time of the run", "s"),
)
# every result column of a run (not a swept parameter): never grouped by
RUN_FIXED = ("run_id",) + SUMMARY_COLUMNS + tuple(m[0] for m in RUN_METRICS)

e = html.escape


def write_report(study_dir: str | os.PathLike, out: str | os.PathLike | None = None, *,
                 anim_seconds: float = 30.0, gif_seconds: float = 6.0,
                 max_rows: int = MAX_ROWS, gif: bool = True,
                 log: Callable[[str], None] | None = None) -> Path:
    """Render the study at `study_dir` into `out` (default STUDY/report/) and return the
    path of report.html. `anim_seconds`: the span of the browser animation (from the run's
    start); `gif_seconds`: the GIF's; `max_rows`: the largest runs table shown row by row.
    A bad study raises ParameterError before anything is written."""
    check_range("anim_seconds", anim_seconds, 0.04, 600.0, unit="s")
    check_range("gif_seconds", gif_seconds, 0.04, 120.0, unit="s")
    say = log or (lambda msg: None)
    study = load_study(study_dir)
    out_dir = Path(study_dir) / "report" if out is None else Path(out)
    check_output_dir("--out", out_dir, REPORT_FILES)
    base = out_dir.parent
    made = [p for p in (base, *base.parents) if not p.exists()]  # folders we would create
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=base))
    try:
        written = _render(study, tmp, anim_seconds=anim_seconds, gif_seconds=gif_seconds,
                          max_rows=max_rows, gif=gif, say=say)
        out_dir.mkdir(parents=True, exist_ok=True)
        for name in written:  # the figures first, the page last
            os.replace(tmp / name, out_dir / name)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for p in made:  # innermost first; only the empty folders this call made
            try:
                p.rmdir()
            except OSError:
                break
        raise
    shutil.rmtree(tmp, ignore_errors=True)
    return out_dir / "report.html"


# -- rendering --------------------------------------------------------------------------------
def _render(study: Study, tmp: Path, *, anim_seconds: float, gif_seconds: float,
            max_rows: int, gif: bool, say) -> list[str]:
    from .study_plots import fig3_figure, fig4_figure, fig5_figure, save_png

    written: list[str] = []
    figs: dict[str, Path] = {}
    for name, data, draw in (("fig3", study.fig3, fig3_figure), ("fig4", study.fig4,
                                                                   fig4_figure),
                             ("fig5", study.fig5, fig5_figure)):
        if data is None:
            continue
        say(f"drawing {name}.png")
        figs[name] = save_png(draw(data, quick=study.quick), tmp / f"{name}.png")
        written.append(f"{name}.png")
    anim_json = None
    if study.animation is not None and study.animation.t.size >= 2:
        anim_json = animation_frames(study.animation, seconds=anim_seconds)
        if gif:
            from .animation import animate, frame_count

            r = study.animation
            end = min(gif_seconds, r.end_time * r.params.units.time_s)
            say(f"hopper.gif: {frame_count(0.0, end, ANIM_FPS, 1.0)} frames (0 to {end:.2f} s)")
            animate(r, tmp / "hopper.gif", fps=ANIM_FPS, end_s=end)
            written.append("hopper.gif")
    page = render_html(study, figs, anim_json, max_rows=max_rows,
                       gif_name="hopper.gif" if "hopper.gif" in written else None)
    atomic_write(tmp / "report.html", lambda p: Path(p).write_text(page, encoding="utf-8"))
    written.append("report.html")
    return written


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return f"{int(v):,}".replace(",", " ")
    if isinstance(v, float | np.floating):
        return "-" if not math.isfinite(float(v)) else f"{float(v):.{digits}g}"
    return str(v)


def _table(header: list[str] | None, rows: list[list[str]], *, cls: str = "", id_: str = "",
           raw: bool = False) -> str:
    """An HTML table (no header row for `header=None`); cells are escaped unless `raw`
    (cells already HTML)."""
    esc = (lambda s: s) if raw else e
    head = "".join(f"<th>{esc(h)}</th>" for h in header or [])
    body = "".join("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>" for r in rows)
    attrs = (f' class="{cls}"' if cls else "") + (f' id="{id_}"' if id_ else "")
    thead = f"<thead><tr>{head}</tr></thead>" if header else ""
    return f"<table{attrs}>{thead}<tbody>{body}</tbody></table>"


def _identity(study: Study) -> str:
    i = study.info
    rows = [["kind", i["kind"]], ["command", i.get("command", "-")],
            ["created (UTC)", i.get("created_utc", "-")],
            ["wall time of the whole study", f"{i['wall_s']:.1f} s" if i.get("wall_s")
             is not None else "-"],
            ["runs", f"{_fmt(i.get('n_runs'))} ({_fmt(i.get('n_failed_runs'))} fell or "
             "failed)"],
            ["monopod version", i.get("package_version", "-")]]
    for k, v in (i.get("grid") or {}).items():
        vals = ", ".join(_fmt(x) for x in v[:30]) + (f", ... ({len(v)} values)"
                                                     if len(v) > 30 else "")
        rows.append([f"grid: {k}", vals])
    rules = "".join(f"<li><b>{e(k)}</b>: {e(v)}</li>" for k, v in
                    (i.get("rules") or {}).items())
    quick = ('<p class="quick" id="quick-banner"><b>QUICK RUN.</b> Smoke-test settings '
             "(short runs, few seeds): the numbers below are real but are not the paper's "
             "protocol; run the full study for Table I.</p>" if study.quick else "")
    missing = (f'<p class="note">Not in this study: {e(", ".join(study.missing))}.</p>'
               if study.missing else "")
    return (f"{quick}{_table(None, rows, cls='meta')}"
            + (f"<h3>Rules</h3><ul id='rules'>{rules}</ul>" if rules else "") + missing)


def _table1(study: Study) -> str:
    t = study.table1
    scen = [str(s) for s in t["scenarios"]]
    from .study_plots import FEATURES

    header = ["quantity", "source"] + [f"scenario {s} ({FEATURES.get(int(s), '')})"
                                       for s in scen]
    order = {k: i for i, k in enumerate(TABLE1_KEYS)}
    rows_by_key: dict[str, list[dict]] = {}
    for r in t["rows"]:
        rows_by_key.setdefault(r["key"], []).append(r)
    body = []
    for key in sorted(rows_by_key, key=lambda k: order.get(k, 99)):
        rows = sorted(rows_by_key[key], key=lambda r: r["mu"])
        paper = next((r["paper"] for r in rows if r.get("paper")), {})
        n = len(rows) + 1
        label = e(rows[0]["label"])
        cells = "".join(f'<td class="paper">{e(paper.get(s, ""))}</td>' for s in scen)
        body.append(f'<tr class="first"><th rowspan="{n}" scope="row">{label}</th>'
                    f'<td class="src">paper</td>{cells}</tr>')
        for r in rows:
            tds = []
            for s in scen:
                c = r["cells"].get(s)
                if c is None:
                    tds.append('<td class="na"></td>')
                    continue
                v = c.get("value")
                cls = ("yes" if v is True else "no" if v is False else
                       "na" if v is None else "num")
                tds.append(f'<td class="{cls}">{e(c["text"])}</td>')
            q = " (quick)" if study.quick else ""
            body.append(f'<tr><td class="src">measured, &mu; = {r["mu"]:g}{q}</td>'
                        f'{"".join(tds)}</tr>')
    head = "".join(f"<th>{e(h)}</th>" for h in header)
    rules = {k: v for k, v in (study.info.get("rules") or {}).items()
             if any(w in k.lower() for w in ("surviv", "seed", "mu", "friction"))}
    stated = ("<p id='table1-rules'>" + "; ".join(f"<b>{e(k)}</b>: {e(v)}"
                                                   for k, v in rules.items()) + ".</p>"
              if rules else "<p class='note'>The study states no survival rule or seeds "
              "(study.json: rules).</p>")
    return (stated + f'<table id="table1" class="table1"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table>'
            '<p class="note">Green: yes / survived; red: no / fell; grey: not measured. '
            "Measured cells are computed by monopod from the runs of this study; the paper's "
            "are quoted from its Table I and text.</p>")


def _col(tab, name: str) -> list:
    return tab.column(name).to_pylist() if name in tab.column_names else []


def _num(values: list) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def _stats(a: np.ndarray) -> list[str]:
    f = a[np.isfinite(a)]
    if not f.size:
        return ["0", "-", "-", "-", "-"]
    return [_fmt(int(f.size)), _fmt(f.min()), _fmt(float(np.median(f))), _fmt(f.mean()),
            _fmt(f.max())]


def _runs(study: Study, max_rows: int) -> str:
    tab = study.runs
    n = tab.num_rows
    status = _col(tab, "status")
    cnt = Counter(status)
    parts = []
    share = ", ".join(f"{cnt.get(s, 0)} {s} ({100 * cnt.get(s, 0) / max(n, 1):.1f} %)"
                      for s in ("ok", "fell", "error"))
    parts.append(f'<p id="runs-count" data-rows="{n}">{n} runs: {e(share)}.</p>')
    want = study.info.get("n_runs")
    if isinstance(want, int) and want != n:
        parts.append(f'<p class="note">study.json counts {want} runs; runs.parquet holds {n} '
                     "rows (an interrupted sweep holds the runs finished so far).</p>")
    reasons = Counter((s, r) for s, r in zip(status, _col(tab, "failure_reason") or
                                            [""] * n, strict=True) if s != "ok")
    if reasons:
        rows = [[s, r or "-", str(c)] for (s, r), c in reasons.most_common(10)]
        parts.append("<h3>Why runs ended early</h3>"
                     + _table(["status", "reason", "runs"], rows, cls="compact"))
    # the swept parameters: the grid's, else every column that is not a result
    grid = [k for k in (study.info.get("grid") or {}) if k in tab.column_names]
    if not grid:
        grid = [c for c in tab.column_names if c not in RUN_FIXED]
    speed = _num(_col(tab, "steady_speed_cm_s")) if "steady_speed_cm_s" in tab.column_names \
        else np.full(n, np.nan)
    energy = _num(_col(tab, "steady_energy_per_stride_J")) if \
        "steady_energy_per_stride_J" in tab.column_names else np.full(n, np.nan)
    st = np.array(status, dtype=object)
    for k in grid:
        vals = _col(tab, k)
        uniq = sorted(set(vals), key=lambda v: (v is None, v if not isinstance(v, str)
                                                 else 0, str(v)))
        if len(uniq) < 2 and len(grid) > 1:
            continue
        rows = []
        arr = np.array(vals, dtype=object)
        for v in uniq[:MAX_GROUP_VALUES]:
            m = arr == v
            k_ok = int(np.sum(m & (st == "ok")))
            sp = speed[m & (st == "ok")]
            en = energy[m & (st == "ok")]
            rows.append([_fmt(v), str(int(m.sum())), f"{100 * k_ok / max(int(m.sum()), 1):.0f} %",
                         str(int(np.sum(m & (st == "fell")))), str(int(np.sum(m & (st ==
                                                                                   "error")))),
                         _fmt(float(np.nanmedian(sp)) if np.isfinite(sp).any() else None),
                         _fmt(float(np.nanmedian(en)) if np.isfinite(en).any() else None)])
        more = (f'<p class="note">... {len(uniq) - MAX_GROUP_VALUES} more values of {e(k)} '
                "(see runs.parquet)</p>" if len(uniq) > MAX_GROUP_VALUES else "")
        parts.append(f"<h3>By {e(k)}</h3>" + _table(
            [k, "runs", "ok", "fell", "error", "median speed, 2nd half [cm/s] (ok runs)",
             "median energy per stride, 2nd half [J] (ok runs)"], rows, cls="compact") + more)
    rows = [[f"{what} [{unit}]" if unit != "-" else what] + _stats(_num(_col(tab, c)))
            for c, what, unit in RUN_METRICS if c in tab.column_names]
    if rows:
        parts.append("<h3>Results over all runs</h3>" + _table(
            ["quantity", "runs with a value", "min", "median", "mean", "max"], rows,
            cls="compact", id_="runs-stats"))
    if "worker" in tab.column_names:
        wall = _num(_col(tab, "wall_s")) if "wall_s" in tab.column_names else np.zeros(n)
        wk = Counter(_col(tab, "worker"))
        warr = np.array(_col(tab, "worker"), dtype=object)
        rows = [[str(w), str(c), _fmt(float(np.nansum(wall[warr == w])))]
                for w, c in sorted(wk.items(), key=lambda x: str(x[0]))[:MAX_GROUP_VALUES]]
        parts.append("<h3>Workers</h3>" + _table(["worker", "runs", "wall time of its runs [s]"],
                                                 rows, cls="compact"))
    cols = [c for c in tab.column_names if c != "error"]
    if n <= max_rows:
        pyl = tab.select(cols).to_pylist()
        rows = [[_fmt(r[c]) for c in cols] for r in pyl]
        parts.append(f"<h3>Every run ({n})</h3><div class='runs-wrap'>"
                     + _table(cols, rows, cls="compact runs", id_="runs-rows") + "</div>")
    else:
        parts.append(f'<p class="note" id="runs-aggregated">{n} rows: shown as aggregates '
                     f"(every row is shown up to {max_rows}); the table itself is "
                     "runs.parquet.</p>")
    errs = [i for i, s in enumerate(status) if s == "error"]
    if errs:
        errtxt = _col(tab, "error") or [""] * n
        ids = _col(tab, "run_id")
        rows = [[str(ids[i]), (errtxt[i] or "")[-400:]] for i in errs[:20]]
        parts.append(f"<h3>Runs that failed with an error ({len(errs)}; first 20)</h3>"
                     + _table(["run_id", "error (end of the traceback)"], rows,
                              cls="compact"))
    return "".join(parts)


def _robustness(study: Study) -> str:
    rows = [[r["knob"], "not found" if r.get("threshold") is None else
             f"{_fmt(float(r['threshold']))} {r['unit']}", r["rule"]] for r in study.robustness]
    return _table(["knob", "largest value survived", "rule"], rows, cls="compact",
                  id_="robustness")


def _rough_grid(study: Study) -> str:
    from ..experiments.tables import grid_table

    head, rows = grid_table(study.rough_grid)
    seeds = study.rough_grid[0].get("seeds") or []
    note = ("<p>The largest sigma (heights N(0, sigma&sup2;) every 2.9 cm) that the rule's "
            "share of the evaluation seeds " + (f"{seeds[0]}-{seeds[-1]} " if seeds else "")
            + "survive (never used by the tuning), with the share of landings on faces "
            "steeper than the friction cone there, and where the bisection's bracket failed "
            "the survivors and the falls by cause."
            + (f" The tuned controller's levers: the file {html.escape(tf)}."
               if (tf := study.info.get("tuned_file")) else "")
            + (f" The learned policy: the file {html.escape(pf)}."
               if (pf := study.info.get("policy_file")) else "") + "</p>")
    return note + _table(head, rows, cls="compact", id_="rough-grid")


# -- the browser animation ------------------------------------------------------------------
def animation_frames(result, *, seconds: float = 30.0, fps: float = ANIM_FPS) -> dict:
    """Frame data of the browser animation (cm, s): per frame the hopper's drawing from
    `animation.hopper_pose` (the GIF's), the terrain height under the hip, the contact mode
    and the forward speed; the terrain profile along the way. JSON-ready."""
    from ..describe import controller_text, terrain_text
    from ..simulator import core
    from .animation import HEIGHT_L0, hopper_pose

    u = result.params.units
    cm, ts = u.factor("length_cm"), u.time_s
    t = result.t * ts
    end = min(seconds, float(t[-1])) if t.size else 0.0
    ft = np.arange(0.0, end + 1e-12, 1.0 / fps)
    idx = np.clip(np.searchsorted(t, ft), 0, max(t.size - 1, 0))
    ter = result.terrain
    window = 4.2  # l0, as the GIF
    r2 = lambda a: np.round(np.asarray(a, float) * cm, 2).ravel().tolist()  # noqa: E731
    keys = ("body", "thigh", "shank", "leg_spring", "hip_spring", "foot")
    frames: dict[str, list] = {k: [] for k in keys}
    zc, mode, v = [], [], []
    sf = u.factor("speed_cm")
    for i in idx:
        g = hopper_pose(result.q[i], result.u[i], result.params.alpha0)
        for k in keys:
            frames[k].append(r2(g[k]))
        zc.append(round(float(ter.height(float(result.q[i, 0]))) * cm, 2))
        mode.append(core.CONTACT_MODES[int(result.contact[i])])
        v.append(round(float(result.qd[i, 0]) * sf, 2))
    xs = result.q[idx, 0] if idx.size else np.zeros(1)
    tx = np.arange(xs.min() - window, xs.max() + window, 0.5 / cm)  # every 0.5 cm
    ctl = controller_text(result.meta.get("controller", {}), u)
    return {"fps": fps, "t": [round(float(x), 4) for x in ft], "window_cm": window * cm,
            "height_cm": HEIGHT_L0 * cm, "below_cm": 0.3 * cm, "zc": zc, "mode": mode,
            "v": v, **frames, "tx": r2(tx), "ty": r2(ter.height(tx)),
            "title": f"{ctl} on {terrain_text(ter, u)}",
            "run_end_s": float(result.end_time * ts),
            "outcome": (f"fell at {result.end_time * ts:.2f} s: {result.failure_reason}"
                        if result.failed else f"no fall in {result.end_time * ts:.2f} s")}


ANIM_JS = r"""
(function () {
  const D = JSON.parse(document.getElementById('anim-data').textContent);
  const cv = document.getElementById('anim');
  const ctx = cv.getContext('2d');
  const out = document.getElementById('anim-time');
  const btn = document.getElementById('anim-play');
  const seek = document.getElementById('anim-seek');
  const rate = document.getElementById('anim-rate');
  const n = D.t.length;
  const M = {l: 56, r: 12, t: 30, b: 40};
  let k = 0, playing = true, last = null, pt = 0;
  seek.max = n - 1;
  function view(i) {
    const hx = D.body[i][0] / 2 + D.body[i][2] / 2;
    const x0 = hx - D.window_cm / 2, y0 = D.zc[i] - D.below_cm;
    const W = cv.width - M.l - M.r, H = cv.height - M.t - M.b;
    const s = Math.min(W / D.window_cm, H / D.height_cm);
    const ox = M.l + (W - s * D.window_cm) / 2, oy = M.t + H - (H - s * D.height_cm) / 2;
    return {x0: x0, y0: y0, s: s, X: x => ox + (x - x0) * s, Y: y => oy - (y - y0) * s,
            w: D.window_cm, h: D.height_cm, ox: ox, oy: oy};
  }
  function poly(v, pts, color, width) {
    ctx.beginPath();
    for (let j = 0; j < pts.length; j += 2) {
      const X = v.X(pts[j]), Y = v.Y(pts[j + 1]);
      if (j === 0) ctx.moveTo(X, Y); else ctx.lineTo(X, Y);
    }
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.lineCap = 'round'; ctx.stroke();
  }
  function draw(i) {
    const v = view(i);
    ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, cv.width, cv.height);
    ctx.save();
    ctx.beginPath(); ctx.rect(v.ox, v.oy - v.h * v.s, v.w * v.s, v.h * v.s); ctx.clip();
    ctx.strokeStyle = '#e4e4e4'; ctx.lineWidth = 1; ctx.font = '11px sans-serif';
    const step = 10;
    for (let gx = Math.ceil(v.x0 / step) * step; gx <= v.x0 + v.w; gx += step) {
      ctx.beginPath(); ctx.moveTo(v.X(gx), v.oy);
      ctx.lineTo(v.X(gx), v.oy - v.h * v.s); ctx.stroke();
    }
    for (let gy = Math.ceil(v.y0 / step) * step; gy <= v.y0 + v.h; gy += step) {
      ctx.beginPath(); ctx.moveTo(v.ox, v.Y(gy));
      ctx.lineTo(v.ox + v.w * v.s, v.Y(gy)); ctx.stroke();
    }
    // terrain, filled below
    ctx.beginPath();
    let started = false;
    for (let j = 0; j < D.tx.length; j++) {
      if (D.tx[j] < v.x0 - 2 || D.tx[j] > v.x0 + v.w + 2) continue;
      if (!started) { ctx.moveTo(v.X(D.tx[j]), v.Y(D.ty[j])); started = true; }
      else ctx.lineTo(v.X(D.tx[j]), v.Y(D.ty[j]));
    }
    ctx.lineTo(v.X(v.x0 + v.w + 2), v.oy + 5); ctx.lineTo(v.X(v.x0 - 2), v.oy + 5); ctx.closePath();
    ctx.fillStyle = '#efe2d0'; ctx.fill();
    ctx.strokeStyle = '#8b4513'; ctx.lineWidth = 1.5; ctx.stroke();
    // the foot's path over the last 400 frames
    const path = [];
    for (let j = Math.max(0, i - 400); j <= i; j++) path.push(D.foot[j][0], D.foot[j][1]);
    poly(v, path, 'rgba(44,160,44,0.7)', 1);
    poly(v, D.leg_spring[i], '#666', 1);
    poly(v, D.hip_spring[i], '#666', 1);
    poly(v, D.shank[i], '#ff7f0e', 3);
    poly(v, D.thigh[i], '#1f77b4', 5);
    poly(v, D.body[i], '#000', 4);
    ctx.beginPath(); ctx.arc(v.X(D.foot[i][0]), v.Y(D.foot[i][1]), 4, 0, 2 * Math.PI);
    ctx.fillStyle = '#d62728'; ctx.fill();
    ctx.restore();
    // axes in cm
    ctx.strokeStyle = '#000'; ctx.lineWidth = 1;
    ctx.strokeRect(v.ox, v.oy - v.h * v.s, v.w * v.s, v.h * v.s);
    ctx.fillStyle = '#000'; ctx.font = '11px sans-serif'; ctx.textAlign = 'center';
    for (let gx = Math.ceil(v.x0 / 20) * 20; gx <= v.x0 + v.w; gx += 20)
      ctx.fillText(gx.toFixed(0), v.X(gx), v.oy + 14);
    ctx.textAlign = 'right';
    for (let gy = Math.ceil(v.y0 / 20) * 20; gy <= v.y0 + v.h; gy += 20)
      ctx.fillText(gy.toFixed(0), v.ox - 4, v.Y(gy) + 4);
    ctx.textAlign = 'center';
    ctx.fillText('x [cm]', v.ox + v.w * v.s / 2, v.oy + 30);
    ctx.save(); ctx.translate(14, v.oy - v.h * v.s / 2); ctx.rotate(-Math.PI / 2);
    ctx.fillText('y [cm]', 0, 0); ctx.restore();
    ctx.textAlign = 'left'; ctx.font = '12px monospace';
    const txt = 't = ' + D.t[i].toFixed(2) + ' s  ' + D.mode[i].padEnd(6) + "  x' = " +
                D.v[i].toFixed(1) + ' cm/s';
    ctx.fillText(txt, v.ox + 6, v.oy - v.h * v.s + 16);
    ctx.font = '12px sans-serif'; ctx.fillText(D.title, M.l, 18);
    out.textContent = 't = ' + D.t[i].toFixed(2) + ' s';
    cv.dataset.frame = String(i);
    cv.dataset.t = D.t[i].toFixed(2);
    seek.value = String(i);
  }
  function frame(now) {
    if (playing) {
      if (last !== null) pt += (now - last) / 1000 * parseFloat(rate.value);
      last = now;
      const span = D.t[n - 1] - D.t[0] + 1 / D.fps;
      if (pt >= span) pt = pt % span;
      const j = Math.min(n - 1, Math.floor(pt * D.fps));
      if (j !== k || cv.dataset.frame === undefined) { k = j; draw(k); }
    } else last = null;
    requestAnimationFrame(frame);
  }
  btn.addEventListener('click', function () {
    playing = !playing; btn.textContent = playing ? 'pause' : 'play';
    cv.dataset.playing = String(playing);
  });
  seek.addEventListener('input', function () {
    k = parseInt(seek.value, 10); pt = k / D.fps; draw(k);
  });
  cv.dataset.playing = 'true';
  draw(0);
  requestAnimationFrame(frame);
})();
"""

CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1300px; padding: 0 1em;
       color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: left; vertical-align: top; }
thead th { background: #f0f0f0; }
table.meta td:first-child { font-weight: bold; white-space: nowrap; }
table.table1 td.paper { font-style: italic; color: #555; background: #fafafa; }
table.table1 td.yes { background: #e3f4e1; } table.table1 td.no { background: #f9e0e0; }
table.table1 td.na { background: #f3f3f3; color: #888; }
table.table1 td.src { white-space: nowrap; color: #444; }
table.table1 tr.first > * { border-top: 2px solid #888; }
table.compact td { font-family: monospace; font-size: 0.95em; }
.runs-wrap { max-height: 32em; overflow: auto; }
.quick { background: #fff3cd; border: 1px solid #e0c060; padding: 0.6em; }
.note { color: #555; font-size: 0.9em; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #444; font-size: 0.9em; max-width: 70em; }
#anim { border: 1px solid #bbb; max-width: 100%; }
.controls { margin: 0.4em 0; } .controls output { font-family: monospace; margin-left: 1em; }
"""


def _figure(name: str, path: Path, caption: str) -> str:
    b64 = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure id="{name}"><img class="fig" id="img-{name}" alt="{e(caption)}" '
            f'src="data:image/png;base64,{b64}"><figcaption>{e(caption)} '
            f"(also {name}.png beside this page)</figcaption></figure>")


def render_html(study: Study, figs: dict[str, Path], anim: dict | None, *,
                max_rows: int = MAX_ROWS, gif_name: str | None = None) -> str:
    """The report page (one string, self-contained)."""
    from .. import __version__

    title = study.info.get("title") or f"monopod {study.kind} study"
    sec: list[str] = [f"<h1>{e(title)}</h1>", "<h2 id='study'>Study</h2>", _identity(study)]
    if study.table1 is not None:
        sec += ["<h2>Table I, measured beside the paper</h2>", _table1(study)]
    caps = {
        "fig3": "Fig. 3: scenarios 1-3 of Table I (open loop, pure feed-forward, + feedback): "
                "actual (solid) against desired (dashed) hip height, pitch, hip angle, leg "
                "length and forward position over time; a dotted red line marks a fall.",
        "fig4": "Fig. 4: scenario 5 (+ regulator) in steady state: positive motor work and "
                "cost of transport per stride against the optimal gait's, and actual against "
                "desired coordinates over the end of the run.",
        "fig5": "Fig. 5: the speed regulator over slopes: red stars the desired speeds where "
                "the robot does not fall, blue circles the speed reached over the second half "
                "of the run with +- the standard deviation of its stride speeds (the variance "
                "is its square), grey crosses desired speeds where it fell.",
    }
    for name in ("fig3", "fig4", "fig5"):
        if name in figs:
            sec += [f"<h2>{e(caps[name].split(':')[0])}</h2>",
                    _figure(name, figs[name], caps[name])]
    if study.rough_grid:
        sec += ["<h2>Rough ground: the paper's, the tuned and the learned controller, both "
                "joins</h2>", _rough_grid(study)]
    if study.robustness is not None:
        sec += ["<h2>Robustness</h2>", _robustness(study)]
    if anim is not None:
        s = study.animation_summary or {}
        extra = f" Run: {e(anim['outcome'])}." + (
            f" Terrain: {e(str(s.get('terrain')))}, friction &mu; = "
            f"{e(_fmt(s.get('friction_mu')))}."
            if s.get("terrain") else "")
        gif = (f' The same drawing as an animated GIF: <a href="{e(gif_name)}">{e(gif_name)}'
               "</a> (beside this page)." if gif_name else "")
        data = json.dumps(anim, separators=(",", ":")).replace("</", "<\\/")
        sec += ["<h2>Animation</h2>",
                f"<p>{e(anim['title'])}: the first {anim['t'][-1]:.2f} s of the run "
                f"(of {anim['run_end_s']:.2f} s) at {anim['fps']:g} frames/s, drawn in the "
                f"browser from the recorded states.{extra}{gif}</p>",
                '<div class="controls"><button id="anim-play" type="button">pause</button> '
                '<label>speed <select id="anim-rate"><option value="0.25">0.25x</option>'
                '<option value="0.5">0.5x</option><option value="1" selected>1x</option>'
                '<option value="2">2x</option></select></label> '
                f'<input id="anim-seek" type="range" min="0" max="{len(anim["t"]) - 1}" '
                'value="0" style="width:40%"> <output id="anim-time">t = 0.00 s</output></div>',
                '<canvas id="anim" width="800" height="450"></canvas>',
                f'<script type="application/json" id="anim-data">{data}</script>',
                f"<script>{ANIM_JS}</script>"]
    if study.runs is not None:
        sec += ["<h2>Runs</h2>", _runs(study, max_rows)]
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    sec.append(f'<p class="note">Written by monopod {e(__version__)} (`monopod report`) at '
               f"{e(stamp)} UTC from {e(str(study.path))}. All quantities in SI units.</p>")
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{e(title)}</title><style>{CSS}</style></head><body>"
            + "\n".join(sec) + "</body></html>\n")
