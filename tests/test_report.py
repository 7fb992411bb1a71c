"""`monopod report`: the page and figures of a study directory (issue 10, item 4).

The study is real (`quick_study` in conftest: short runs of Table I's scenarios made by
`monopod.reporting.study_fixture`); what the page shows is checked against the study's own
files, read here independently (json, numpy, pyarrow). Bad studies are one message naming the
file and field, and a failed report leaves nothing half-written.
"""

from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image

from monopod.cli import main
from monopod.errors import ParameterError
from monopod.reporting import report as report_mod
from monopod.reporting.report import animation_frames, write_report
from monopod.reporting.study import load_study


@pytest.fixture(scope="module")
def full_report(quick_study, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "rep"
    page = write_report(quick_study, out, gif_seconds=1.0, anim_seconds=4.0)
    return quick_study, page


def _copy(study: Path, dst: Path, keep: tuple[str, ...]) -> Path:
    dst.mkdir(parents=True)
    for name in keep:
        src = study / name
        if src.is_dir():
            shutil.copytree(src, dst / name)
        else:
            shutil.copy2(src, dst / name)
    return dst


def _text(html_page: str) -> str:
    """What a reader reads: tags out, entities decoded, white space collapsed."""
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", " ", html_page)))


def test_the_report_holds_every_file_and_figure(full_report):
    study, page = full_report
    out = page.parent
    assert sorted(p.name for p in out.iterdir()) == sorted(report_mod.REPORT_FILES)
    html_page = page.read_text()
    for name in ("fig3", "fig4", "fig5"):
        png = (out / f"{name}.png").read_bytes()
        with Image.open(out / f"{name}.png") as im:
            assert im.size[0] >= 900 and im.size[1] >= 500
        # the page embeds exactly the PNG beside it
        import base64

        assert base64.b64encode(png).decode() in html_page
    with Image.open(out / "hopper.gif") as im:
        assert im.size == (800, 450)
        assert im.n_frames == 26  # 0 to 1 s at 25 frames/s
    # self-contained: no resource outside the page but the GIF link beside it
    srcs = re.findall(r'(?:src|href)="([^"]*)"', html_page)
    assert srcs and all(s.startswith("data:image/png;base64,") or s == "hopper.gif"
                        for s in srcs), [s[:40] for s in srcs]
    assert "http://" not in html_page and "https://" not in html_page


def test_table_one_shows_each_measured_cell_beside_the_papers(full_report):
    study, page = full_report
    t1 = json.loads((study / "table1.json").read_text())
    html_page = page.read_text()
    table = html_page[html_page.index('<table id="table1"'):]
    table = table[: table.index("</table>")]
    text = _text(table)
    assert "measured, μ = 1 (quick)" in text and "measured, μ = 3 (quick)" in text
    assert text.count(" paper ") == len({r["key"] for r in t1["rows"]})
    for r in t1["rows"]:
        for cell in r["cells"].values():
            assert cell["text"] in text
        for s in r["paper"].values():
            assert s in text
    # a cell's colour follows its value: scenario 1 falls (red), scenario 5 does not (green)
    stab = next(r for r in t1["rows"] if r["key"] == "stability" and r["mu"] == 1.0)
    assert stab["cells"]["1"]["value"] is False and stab["cells"]["5"]["value"] is True
    assert f'<td class="no">{html.escape(stab["cells"]["1"]["text"])}</td>' in table
    assert f'<td class="yes">{html.escape(stab["cells"]["5"]["text"])}</td>' in table
    # the rules and the quick mark are stated
    info = json.loads((study / "study.json").read_text())
    assert 'id="quick-banner"' in html_page
    for rule in info["rules"].values():
        assert rule in _text(html_page)


def test_the_fixture_is_made_of_the_runs_it_names(quick_study):
    """The study's cells, figures and rows agree with one another (one set of real runs)."""
    runs = pq.read_table(quick_study / "runs.parquet").to_pylist()
    t1 = json.loads((quick_study / "table1.json").read_text())
    z = np.load(quick_study / "fig3.npz")
    for n in (1, 2, 3):
        row = next(r for r in runs if r["scenario"] == n and r["friction_mu"] == 1.0
                   and r["duration_s"] == 8.0)
        assert (row["status"] == "fell") == bool(str(z[f"s{n}_failure"]))
        assert float(z[f"s{n}_end_s"]) == pytest.approx(row["end_time_s"])
        assert z[f"s{n}_t"][-1] <= row["end_time_s"]
    # Table I's finding: scenarios 1-3 fall, 4 and 5 hop through (the paper's stability row)
    stab = next(r for r in t1["rows"] if r["key"] == "stability" and r["mu"] == 1.0)
    assert [stab["cells"][str(n)]["value"] for n in range(1, 6)] == [False] * 3 + [True] * 2
    f4 = np.load(quick_study / "fig4.npz")
    s5 = next(r for r in runs if r["scenario"] == 5 and r["friction_mu"] == 1.0
              and r["duration_s"] == 8.0 and r["slope_deg"] == 0.0)
    assert float(f4["speed_cm_s"]) == pytest.approx(s5["steady_speed_cm_s"])
    assert np.mean(f4["stride_energy_J"]) == pytest.approx(s5["steady_energy_per_stride_J"])
    assert 0 < float(f4["gait_energy_J"]) < np.mean(f4["stride_energy_J"])


def test_the_browser_animation_draws_the_gifs_hopper(quick_study):
    study = load_study(quick_study)
    r = study.animation
    d = animation_frames(r, seconds=2.0)
    assert len(d["t"]) == 51 and d["t"][-1] == pytest.approx(2.0)
    from monopod import Monopod
    from monopod.reporting.animation import hopper_pose

    cm = r.params.units.factor("length_cm")
    ts = r.params.units.time_s
    m = Monopod(r.params)
    for k in (0, 25, 50):
        i = int(np.searchsorted(r.t * ts, d["t"][k]))
        g = hopper_pose(r.q[i], r.u[i], r.params.alpha0)
        assert d["body"][k] == pytest.approx((g["body"] * cm).ravel(), abs=0.006)
        # the drawn foot is the model's foot
        assert d["foot"][k] == pytest.approx(m.foot(r.q[i]) * cm, abs=0.006)
    assert set(d["mode"]) <= {"flight", "stick", "slide"} and "flight" in d["mode"]


def test_a_study_missing_optional_files_still_renders(quick_study, tmp_path):
    bare = _copy(quick_study, tmp_path / "bare", ("study.json", "runs.parquet"))
    page = write_report(bare)
    assert page == bare / "report" / "report.html"
    html_page = page.read_text()
    assert 'id="runs-count"' in html_page and "<canvas" not in html_page
    assert "table1" not in html_page.split("Not in this study")[0].split("</h1>")[1]
    for name in ("table1.json", "fig3.npz", "fig4.npz", "fig5.parquet", "animation/result.npz"):
        assert name in html_page
    assert sorted(p.name for p in page.parent.iterdir()) == ["report.html"]
    only = _copy(quick_study, tmp_path / "only", ("study.json",))
    assert "runs.parquet" in write_report(only).read_text()


def test_the_runs_of_a_big_study_are_shown_as_aggregates(quick_study, tmp_path):
    study = _copy(quick_study, tmp_path / "s", ("study.json", "runs.parquet"))
    runs = pq.read_table(study / "runs.parquet")
    n = runs.num_rows
    page = write_report(study, tmp_path / "agg", max_rows=n - 1)
    html_page = page.read_text()
    assert 'id="runs-aggregated"' in html_page and 'id="runs-rows"' not in html_page
    status = runs.column("status").to_pylist()
    assert f'data-rows="{n}">{n} runs: {status.count("ok")} ok' in html_page
    # the aggregate by slope counts each slope's runs
    slopes = runs.column("slope_deg").to_pylist()
    sec = html_page[html_page.index("<h3>By slope_deg</h3>"):]
    sec = sec[: sec.index("</table>")]
    for v in sorted(set(slopes)):
        k = slopes.count(v)
        assert f"<td>{v:.4g}</td><td>{k}</td>" in sec
    small = write_report(study, tmp_path / "rows", max_rows=n).read_text()
    rows = small[small.index('id="runs-rows"'):]
    assert rows[: rows.index("</table>")].count("<tr>") == n + 1


@pytest.mark.parametrize("change, field", [
    (None, "has no study.json"),
    ({"format": "monopod-result"}, "study.json: format"),
    ({"version": 2}, "study.json: version"),
    ({"kind": "simulate"}, "study.json: kind"),
    ({"quick": "yes"}, "study.json: quick"),
])
def test_a_bad_study_is_one_message_and_writes_nothing(quick_study, tmp_path, change, field,
                                                       capsys):
    bad = _copy(quick_study, tmp_path / "bad", ("study.json", "runs.parquet"))
    if change is None:
        (bad / "study.json").unlink()
    else:
        info = json.loads((bad / "study.json").read_text())
        info.update(change)
        (bad / "study.json").write_text(json.dumps(info))
    with pytest.raises(ParameterError, match=re.escape(field)):
        write_report(bad)
    assert main(["report", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0] and err[0].startswith("monopod report: error:")
    assert sorted(p.name for p in bad.iterdir()) == sorted(
        ["runs.parquet"] + ([] if change is None else ["study.json"]))


def test_a_bad_file_in_a_study_is_named_with_its_field(quick_study, tmp_path):
    bad = _copy(quick_study, tmp_path / "bad", ("study.json", "runs.parquet", "table1.json"))
    t1 = json.loads((bad / "table1.json").read_text())
    del t1["rows"][2]["mu"]
    (bad / "table1.json").write_text(json.dumps(t1))
    with pytest.raises(ParameterError, match=re.escape("table1.json: rows[2].mu")):
        write_report(bad)
    (bad / "table1.json").write_text("{not json")
    with pytest.raises(ParameterError, match="table1.json.*not valid JSON"):
        write_report(bad)
    (bad / "table1.json").unlink()
    (bad / "fig3.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ParameterError, match="fig3.npz"):
        write_report(bad)
    assert not (bad / "report").exists()
    assert not (tmp_path / "missing").exists()
    with pytest.raises(ParameterError, match="does not exist"):
        write_report(tmp_path / "missing")


def test_a_report_that_fails_midway_leaves_the_old_one_whole(quick_study, tmp_path,
                                                              monkeypatch):
    study = _copy(quick_study, tmp_path / "s", ("study.json", "runs.parquet", "fig4.npz",
                                                "fig5.parquet"))
    page = write_report(study)
    before = {p.name: p.read_bytes() for p in page.parent.iterdir()}
    from monopod.reporting import study_plots

    def broken(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(study_plots, "fig5_figure", broken)  # after fig4.png is written
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_report(study)
    after = {p.name: p.read_bytes() for p in page.parent.iterdir()}
    assert after == before
    assert sorted(p.name for p in study.iterdir()) == sorted(
        ["study.json", "runs.parquet", "fig4.npz", "fig5.parquet", "report"])
    # and without an old report, none at all
    shutil.rmtree(study / "report")
    with pytest.raises(RuntimeError):
        write_report(study)
    assert not (study / "report").exists()
    assert not [p for p in study.iterdir() if p.name.startswith(".")]
    # nor the folders it would have made for --out
    with pytest.raises(RuntimeError):
        write_report(study, tmp_path / "new" / "deeper" / "rep")
    assert not (tmp_path / "new").exists()


def test_the_command_writes_the_report_and_says_where(quick_study, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["report", str(quick_study), "--out", str(out), "--gif-seconds", "0.2",
                 "--anim-seconds", "1"]) == 0
    o = capsys.readouterr().out
    assert f"wrote {out / 'report.html'}" in o and "file://" in o
    assert (out / "hopper.gif").is_file()
    assert main(["report", str(quick_study), "--out", str(out / "report.html")]) == 2
    assert "--out" in capsys.readouterr().err


def test_the_figures_are_labelled_in_si_and_nothing_is_clipped(quick_study):
    from monopod.reporting.study_plots import fig3_figure, fig4_figure, fig5_figure

    st = load_study(quick_study)
    import matplotlib.pyplot as plt

    for fig in (fig3_figure(st.fig3, quick=True), fig4_figure(st.fig4, quick=True),
                fig5_figure(st.fig5, quick=True)):
        try:
            fig.canvas.draw()
            rnd = fig.canvas.get_renderer()
            tight, page = fig.get_tightbbox(rnd), fig.bbox_inches
            assert (tight.x0 >= page.x0 - 0.02 and tight.y0 >= page.y0 - 0.02
                    and tight.x1 <= page.x1 + 0.02 and tight.y1 <= page.y1 + 0.02), tight
            assert "QUICK" in fig._suptitle.get_text()
            labelled = [a for a in fig.axes if a.get_ylabel()]
            assert labelled and all(re.search(r"\[(cm|deg|J|s|cm/s)\]|^COT ",
                                              a.get_ylabel()) for a in labelled)
            assert all(re.search(r"\[(s|cm/s)\]", a.get_xlabel()) for a in fig.axes
                       if a.get_xlabel())
        finally:
            plt.close(fig)


def test_a_run_that_falls_before_its_first_stride_still_renders(quick_study, tmp_path):
    """Fig. 4 and the animation of scenario 2, which falls at 0.25 s without a stride."""
    from monopod.reporting.study_fixture import write_fig4
    from monopod.reporting.study_plots import fig4_figure
    from monopod.scenarios import run_scenario

    study = _copy(quick_study, tmp_path / "fall", ("study.json", "runs.parquet"))
    run = run_scenario(2, duration_s=1.0)
    assert run.summary["fell"] and run.summary["strides"] == 0
    write_fig4(study, run)
    (study / "animation").mkdir()
    run.result.save(study / "animation" / "result.npz")
    st = load_study(study)
    assert st.fig4["stride_energy_J"].size == 0
    fig = fig4_figure(st.fig4)
    assert "no stride in the second half" in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)
    page = write_report(study, gif_seconds=1.0).read_text()
    assert "fell at 0.25 s" in page and "<canvas" in page
    with Image.open(study / "report" / "hopper.gif") as im:
        assert im.n_frames == round(run.summary["duration_s"] * 25) + 1
