"""No long silences: the first compile is announced, long work has a progress bar (issue 8,
item 7)."""

from __future__ import annotations

import io
import time

from monopod.cli import _feedback, main
from monopod.cli._feedback import slow_notice


def test_a_slow_block_is_announced_and_timed_a_fast_one_is_silent():
    out = io.StringIO()
    with slow_notice("compiling", after_s=0.05, stream=out):
        time.sleep(0.3)
    text = out.getvalue()
    assert "monopod: compiling ..." in text and "done in" in text
    out = io.StringIO()
    with slow_notice("compiling", after_s=5.0, stream=out):
        pass
    assert out.getvalue() == ""


def test_simulate_announces_the_kernel_compilation(tmp_path, capsys, monkeypatch):
    import monopod.cli.simulate as cli_sim

    real = cli_sim._warm_up

    def slow_warm_up(*a):  # as slow as a first compile, relative to the threshold
        time.sleep(0.4)
        real(*a)

    monkeypatch.setattr(_feedback, "NOTICE_AFTER_S", 0.05)
    monkeypatch.setattr(cli_sim, "_warm_up", slow_warm_up)
    assert main(["simulate", "--duration", "0.2", "--no-plot", "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert "compiling the simulator's numba kernels" in err and "cached on disk" in err


def test_simulate_and_animate_show_progress(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["simulate", "--duration", "1", "--progress", "--no-plot", "--out",
                 str(out)]) == 0
    assert "simulating" in capsys.readouterr().err
    assert main(["animate", str(out / "result.npz"), "--fps", "10", "--progress"]) == 0
    cap = capsys.readouterr()
    assert cap.out.splitlines()[0].startswith("monopod animate: 11 frames")
    assert "rendering" in cap.err


def test_animate_says_when_the_stored_rows_are_too_sparse_for_the_frame_rate(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["simulate", "--duration", "1", "--log-rate", "10", "--no-plot", "--out",
                 str(out)]) == 0
    capsys.readouterr()
    assert main(["animate", str(out / "result.npz"), "--fps", "20", "--end", "0.3"]) == 0
    assert "stores 10 rows per second" in capsys.readouterr().out
