"""The HTML report in a real browser: headless Chromium (Debian's `chromium`, installed by
.ci/run) loads report.html from a file:// URL through the DevTools protocol (`_chromium`, over
a pipe) and checks what a reader sees: Table I with its rows, every figure decoded, nothing
fetched from outside the page, no script error, and an animation that advances while it
plays, stops when paused, and draws the hopper on the canvas."""

from __future__ import annotations

import json
import os
import struct
import time

import numpy as np
import pytest
from _chromium import Chromium, find_chromium
from PIL import Image

from monopod.reporting.report import write_report

pytestmark = pytest.mark.skipif(
    find_chromium() is None and not os.environ.get("CI"),
    reason="chromium is not installed (apt-get install chromium; .ci/run installs it)")


def _png_size(path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def page(quick_study, tmp_path_factory):
    if find_chromium() is None:  # under CI the browser must be there
        pytest.fail("chromium is not installed, and CI must run the browser test "
                    "(.ci/run installs Debian's chromium package)")
    out = tmp_path_factory.mktemp("browser") / "report"
    html_path = write_report(quick_study, out, gif=False, anim_seconds=8.0)
    with Chromium() as br:
        sid = br.open(html_path.resolve().as_uri())
        yield br, sid, html_path


def test_the_page_shows_table_one_and_every_figure_decoded(page, quick_study):
    br, sid, html_path = page
    t1 = json.loads((quick_study / "table1.json").read_text())
    n_keys = len({r["key"] for r in t1["rows"]})
    tab = br.eval(sid, """(() => { const t = document.querySelector('#table1');
        return t && {rows: t.tBodies[0].rows.length, head: t.tHead.rows[0].cells.length,
                     text: t.innerText}; })()""")
    assert tab is not None, "no Table I in the page"
    assert tab["rows"] == len(t1["rows"]) + n_keys  # a paper row per quantity + measured rows
    assert tab["head"] == 2 + len(t1["scenarios"])
    assert "measured, μ = 1 (quick)" in tab["text"] and "measured, μ = 3 (quick)" in tab["text"]
    imgs = br.eval(sid, """Array.from(document.images).map(i => ({id: i.id,
        complete: i.complete, w: i.naturalWidth, h: i.naturalHeight}))""")
    assert sorted(i["id"] for i in imgs) == ["img-fig3", "img-fig4", "img-fig5"]
    for im in imgs:
        name = im["id"][4:]
        assert im["complete"] and im["w"] > 0, im
        assert (im["w"], im["h"]) == _png_size(html_path.parent / f"{name}.png")
        # the browser decoded the whole picture: pixels on a grid match the PNG file's
        with Image.open(html_path.parent / f"{name}.png") as f:
            ref = np.asarray(f.convert("RGB"), dtype=int)
        pts = [(int(x), int(y)) for x in np.linspace(3, im["w"] - 4, 24)
               for y in np.linspace(3, im["h"] - 4, 24)]
        got = br.eval(sid, f"""(() => {{ const i = document.getElementById('{im["id"]}');
            const c = document.createElement('canvas'); c.width = i.naturalWidth;
            c.height = i.naturalHeight; const g = c.getContext('2d'); g.drawImage(i, 0, 0);
            const d = g.getImageData(0, 0, c.width, c.height).data;
            return {json.dumps(pts)}.map(([x, y]) => {{ const k = 4 * (y * c.width + x);
                return [d[k], d[k + 1], d[k + 2], d[k + 3]]; }}); }})()""")
        got = np.array(got)
        want = np.array([ref[y, x] for x, y in pts])
        same = np.all(np.abs(got[:, :3] - want) <= 8, axis=1) & (got[:, 3] == 255)
        assert same.all(), f"{name}: {int((~same).sum())} of {len(pts)} pixels differ"
    # nothing but the page itself was loaded (inline figures, script and style)
    fetched = br.eval(sid, "performance.getEntriesByType('resource').map(r => r.name)")
    assert [u for u in fetched if not u.startswith("data:")] == []
    assert br.eval(sid, "document.querySelector('#quick-banner') !== null")
    assert br.exceptions() == []


def test_the_animation_advances_pauses_and_draws_the_hopper(page):
    br, sid, _ = page

    def state():
        return br.eval(sid, """(() => { const c = document.getElementById('anim');
            return {frame: parseInt(c.dataset.frame, 10), t: c.dataset.t,
                    readout: document.getElementById('anim-time').textContent,
                    playing: c.dataset.playing}; })()""")

    a = state()
    time.sleep(0.8)
    b = state()
    assert a["readout"].startswith("t = ") and a["readout"].endswith(" s")
    assert b["frame"] != a["frame"] and b["readout"] != a["readout"], (a, b)
    dt = float(b["t"]) - float(a["t"])
    assert dt > 0.1 or float(b["t"]) < float(a["t"])  # on in time, or wrapped round
    br.eval(sid, "document.getElementById('anim-play').click()")
    c = state()
    time.sleep(0.5)
    d = state()
    assert c["playing"] == "false" and d["frame"] == c["frame"] and d["readout"] == c["readout"]
    # the seek bar moves the picture while paused
    br.eval(sid, """(() => { const s = document.getElementById('anim-seek');
        s.value = '100'; s.dispatchEvent(new Event('input')); })()""")
    e = state()
    assert e["frame"] == 100 and e["readout"] == "t = 4.00 s"
    # the canvas holds the drawing: terrain brown, thigh blue, body black, foot red
    px = br.eval(sid, """(() => { const c = document.getElementById('anim');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        const near = (i, r, g, b) => Math.abs(d[i] - r) + Math.abs(d[i + 1] - g)
                                     + Math.abs(d[i + 2] - b) < 40;
        const n = {thigh: 0, body: 0, foot: 0, terrain: 0, white: 0};
        for (let i = 0; i < d.length; i += 4) {
          if (near(i, 31, 119, 180)) n.thigh++; else if (near(i, 0, 0, 0)) n.body++;
          else if (near(i, 214, 39, 40)) n.foot++; else if (near(i, 239, 226, 208)) n.terrain++;
          else if (near(i, 255, 255, 255)) n.white++;
        }
        return n; })()""")
    assert px["thigh"] > 50 and px["body"] > 50 and px["foot"] > 10 and px["terrain"] > 1000, px
    br.eval(sid, "document.getElementById('anim-play').click()")
    f = state()
    time.sleep(0.5)
    assert state()["frame"] != f["frame"] and f["playing"] == "true"
    assert br.exceptions() == []
