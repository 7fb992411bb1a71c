"""The shared command-line options declared once (`monopod.cli.options`): one range, one
default and one help per option in every subcommand and the sweep space; no option the run
would ignore is accepted; nothing is written for a refused command."""

import argparse
import socket

import pytest

from monopod.cli import build_parser, main
from monopod.cli import options as opts
from monopod.errors import ParameterError
from monopod.experiments.space import FIELDS


def _sub(name):
    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    return sub[name]


def _action(parser, flag):
    return next(a for a in parser._actions if flag in a.option_strings)


def _refused(argv, needle, capsys, tmp_path=None):
    """argv exits 2 (argparse or the command) with one line naming `needle`, no traceback."""
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert needle in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("dest", sorted(opts.OPTIONS))
def test_each_shared_option_has_one_range_in_every_subcommand(dest):
    o = opts.OPTIONS[dest]
    for name in ("simulate", "scenario"):
        a = _action(_sub(name), o.flag)
        assert o.range_text(unit=False) in a.help and "(default " in a.help, (name, a.help)
        with pytest.raises(argparse.ArgumentTypeError, match="outside"):
            a.type(f"{o.hi * 10:g}")
        if o.allow_inf:
            assert a.type("inf") == float("inf")
    sweep_name = {"duration": "duration_s", "control_rate": "control_rate_hz",
                  "friction": "friction_mu"}.get(dest)
    if sweep_name:
        f = FIELDS[sweep_name]
        assert (f.lo, f.hi, f.lo_open, f.allow_inf, f.default) == (
            o.lo, o.hi, o.lo_open, o.allow_inf, o.default)


def test_control_rate_is_one_range():
    sim = _action(_sub("simulate"), "--control-rate")
    sc = _action(_sub("scenario"), "--control-rate")
    for text in ("50", "2e5"):  # simulate took [1, 1e6], scenario and the sweep [100, 1e5]
        for a in (sim, sc):
            with pytest.raises(argparse.ArgumentTypeError, match=r"\[100, 100000\] Hz"):
                a.type(text)
    with pytest.raises(ParameterError, match="control_rate_hz"):
        FIELDS["control_rate_hz"].check(50)


@pytest.mark.parametrize("name", ["simulate", "scenario", "sweep", "report"])
def test_every_help_shows_its_default(name):
    for a in _sub(name)._actions:
        if not a.option_strings or a.dest == "help":
            continue
        assert "default" in a.help or "required" in a.help, (a.option_strings, a.help)


def test_scenario_gait_speed_help_is_true():
    gs = _action(_sub("scenario"), "--gait-speed").help
    assert not gs.startswith("scenario 5")  # it names the tracked gait of every scenario


@pytest.mark.parametrize("controller", ["passive", "gait"])
def test_saturate_refused_where_the_clip_cannot_act(controller, tmp_path, capsys):
    out = tmp_path / "x"
    _refused(["simulate", "--controller", controller, "--saturate", "--out", str(out)],
             "--saturate", capsys)
    assert not out.exists()


@pytest.mark.parametrize("extra, needle", [
    (["--duration", "30"], "--duration"),
    (["--out", "OUT"], "--out"),
    (["--no-plot"], "--no-plot"),
    (["--friction", "3"], "--friction"),
    (["--no-progress"], "--progress"),
    (["--log-rate", "100"], "--log-rate"),
])
def test_floquet_refuses_the_options_of_a_run(extra, needle, tmp_path, capsys):
    extra = [str(tmp_path / "o") if e == "OUT" else e for e in extra]
    err = _refused(["scenario", "5", "--floquet", *extra], needle, capsys)
    assert "--floquet" in err
    assert not (tmp_path / "o").exists()


def test_scenario_speed_and_gait_speed_both_naming_the_gait(capsys, tmp_path):
    _refused(["scenario", "4", "--speed", "9", "--gait-speed", "14.5", "--out",
              str(tmp_path / "o")], "--gait-speed", capsys)
    assert not (tmp_path / "o").exists()


def test_scenario_memory_advice_names_the_cli_options(tmp_path, capsys):
    out = tmp_path / "o"
    err = _refused(["scenario", "5", "--duration", "20000", "--out", str(out)], "--duration",
                   capsys)
    assert "--log-rate" in err and "log_rate_hz" not in err and "duration_s" not in err
    assert not out.exists()


def test_scenario_takes_log_rate_and_max_memory():
    a = build_parser().parse_args(["scenario", "5", "--log-rate", "100", "--max-memory", "64"])
    assert (a.log_rate, a.max_memory) == (100.0, 64.0)
    a = build_parser().parse_args(["scenario", "5"])
    assert not opts.typed(a, "duration") and a.duration == 150.0
    assert not opts.typed(a, "out") and a.out == "runs/scenario"


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("address", ["notaurl", "tcp://host:0", "http://x:1:2", "CLOSED"])
def test_sweep_bad_or_unreachable_scheduler_is_one_line_and_writes_nothing(
        address, tmp_path, capsys):
    if address == "CLOSED":
        address = f"tcp://127.0.0.1:{_closed_port()}"
    out = tmp_path / "sw"
    _refused(["sweep", "--param", "scenario=5", "--duration", "0.1", "--scheduler", address,
              "--out", str(out)], "--scheduler", capsys)
    assert not out.exists()


def test_sweep_scheduler_check_passes_a_real_scheduler():
    from distributed import LocalCluster

    from monopod.cli.sweep import check_scheduler

    with LocalCluster(n_workers=0, processes=False, protocol="tcp",
                      dashboard_address=":0") as cluster:
        check_scheduler(cluster.scheduler_address)  # no error


def test_run_sweep_leaves_nothing_for_a_scheduler_that_does_not_answer(tmp_path,
                                                                      monkeypatch):
    from monopod.experiments import sweep
    from monopod.experiments.sweep import run_sweep

    monkeypatch.setattr(sweep, "SCHEDULER_TIMEOUT_S", 2.0)  # (20 s for a real cluster)
    out = tmp_path / "sw"
    with pytest.raises(ParameterError, match="scheduler"):
        run_sweep({"scenario": [5]}, out, fixed={"duration_s": 0.1},
                  scheduler=f"tcp://127.0.0.1:{_closed_port()}")
    assert not out.exists()


@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--controller", "gait", "--gait", "MISSING"], "--gait = "),
    (["simulate", "--controller", "gait", "--gait", "TEXT"], "this file is a text file"),
    (["simulate", "--set", "m1=-2"], "--set m1 = "),
    (["scenario", "3", "--controller", "tuned"], "--controller = "),
    (["sweep", "--grid", "MISSING"], "this path is missing"),
    (["sweep", "--grid", "TEXT"], "this file is a text file"),
    (["sweep", "--grid", "DIR"], "this path is a folder"),
])
def test_inputs_named_as_typed_and_files_described_as_they_are(argv, needle, tmp_path,
                                                               capsys):
    (tmp_path / "t.txt").write_text("hello\n")
    sub = {"MISSING": str(tmp_path / "nope.toml"), "TEXT": str(tmp_path / "t.txt"),
           "DIR": str(tmp_path)}
    out = tmp_path / "o"
    _refused([sub.get(w, w) for w in argv] + ["--out", str(out)], needle, capsys)
    assert not out.exists()


def test_one_list_of_actuation_names_and_one_gait_speed_rule():
    from monopod.control.paper import ACTUATIONS
    from monopod.scenarios import nearest_library_speed, tracked_gait_speed
    from monopod.simulator import controller

    assert ACTUATIONS is controller.LAW_ACTUATIONS
    assert set(controller.ACTUATIONS) - set(ACTUATIONS) == {"force-or-motor"}
    assert tuple(_action(_sub("scenario"), "--actuation").choices) == ACTUATIONS
    assert tracked_gait_speed(4, 9.0) == 9.0  # 1-4: the speed names the gait
    assert tracked_gait_speed(5, 9.3) == nearest_library_speed(9.3)  # 5: the nearest gait
    assert tracked_gait_speed(5, 9.3, 20.0) == 20.0 and tracked_gait_speed(3, None) is None


def test_event_codes_invert_event_names():
    from monopod.simulator.result import EVENT_CODES, EVENT_NAMES

    assert {EVENT_NAMES[c]: c for c in EVENT_CODES.values()} == EVENT_CODES
    assert len(EVENT_CODES) == len(EVENT_NAMES)


def test_sweep_list_params_refuses_the_options_of_a_sweep(capsys):
    _refused(["sweep", "--list-params", "--param", "scenario=5"], "--param", capsys)
    assert main(["sweep", "--list-params"]) == 0


def test_report_refuses_gif_seconds_without_a_gif(capsys):
    _refused(["report", "nowhere", "--no-gif", "--gif-seconds", "3"], "--gif-seconds", capsys)


def test_no_plot_removes_the_plot_of_an_earlier_run(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["simulate", "--duration", "0.2", "--out", str(out)]) == 0
    assert (out / "plot.png").is_file()
    assert main(["simulate", "--duration", "0.2", "--no-plot", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.npz", "summary.json"]
    assert "removed plot.png of an earlier run" in capsys.readouterr().out
