"""Gait files: round trip, atomic writes, and the loader's rejection of bad files; the
shipped library; the motor command interpolation."""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np
import pytest

from monopod import MonopodError, ParameterError, RobotParams
from monopod.gaits import (
    FORMAT_VERSION,
    GaitFileError,
    gait_motor_command,
    load_gait,
    save_gait,
)
from monopod.gaits.gait import CHANNELS, PHASES
from monopod.gaits.library import LIBRARY_SPEEDS_CM_S, list_library, load_library_gait


@pytest.fixture(scope="module")
def gait():
    return load_library_gait(14.5)


def _rewrite(src, dst, *, meta_edit=None, drop=None, replace=None):
    """Copy a gait file, editing its metadata or arrays (to forge bad files)."""
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"][()]))
    if meta_edit:
        meta_edit(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    for k in drop or ():
        arrays.pop(k)
    arrays.update(replace or {})
    np.savez(dst, **arrays)
    return dst


def test_round_trip(gait, tmp_path):
    path = save_gait(gait, tmp_path / "g.npz")
    g2 = load_gait(path, RobotParams.reference())
    assert g2.speed == gait.speed and g2.period == gait.period
    assert g2.durations == gait.durations and g2.physics_hash == gait.physics_hash
    for name in PHASES:
        for ch in CHANNELS:
            np.testing.assert_array_equal(getattr(g2.phases[name], ch),
                                          getattr(gait.phases[name], ch))
    assert g2.cost["work_positive"] == gait.cost["work_positive"]
    assert g2.cot == gait.cot
    # plain npz without pickles, and no temporary file left behind
    with np.load(path, allow_pickle=False) as z:
        assert json.loads(str(z["meta"][()]))["format_version"] == FORMAT_VERSION
    assert sorted(os.listdir(tmp_path)) == ["g.npz"]


def test_failed_write_leaves_nothing(gait, tmp_path, monkeypatch):
    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError):
        save_gait(gait, tmp_path / "g.npz")
    assert os.listdir(tmp_path) == []


def test_rejects_malformed_file(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip archive")
    with pytest.raises(GaitFileError) as e:
        load_gait(bad)
    assert e.value.field == "path"
    with pytest.raises(GaitFileError, match="path"):
        load_gait(tmp_path / "missing.npz")
    with zipfile.ZipFile(tmp_path / "nometa.npz", "w") as zf:
        zf.writestr("x.npy", b"")
    with pytest.raises(GaitFileError) as e:
        load_gait(tmp_path / "nometa.npz")
    assert isinstance(e.value, (ParameterError, MonopodError))


def test_rejects_wrong_version(gait, tmp_path):
    src = save_gait(gait, tmp_path / "g.npz")

    def edit(m):
        m["format_version"] = FORMAT_VERSION + 1

    with pytest.raises(GaitFileError) as e:
        load_gait(_rewrite(src, tmp_path / "v.npz", meta_edit=edit))
    assert e.value.field == "format_version"


def test_rejects_other_robot_parameters(gait, tmp_path):
    src = save_gait(gait, tmp_path / "g.npz")
    with pytest.raises(GaitFileError) as e:
        load_gait(src, RobotParams.remy2011())
    assert e.value.field == "physics_hash" and "other robot parameters" in str(e.value)

    def tamper(m):  # params edited but the hash kept: the file is inconsistent
        m["params"]["k_l"] = 20.0

    with pytest.raises(GaitFileError) as e:
        load_gait(_rewrite(src, tmp_path / "t.npz", meta_edit=tamper))
    assert e.value.field == "physics_hash"


def test_rejects_missing_fields(gait, tmp_path):
    src = save_gait(gait, tmp_path / "g.npz")
    with pytest.raises(GaitFileError) as e:
        load_gait(_rewrite(src, tmp_path / "a.npz", drop=["stance.lam"]))
    assert e.value.field == "stance.lam"

    def no_speed(m):
        del m["speed"]

    with pytest.raises(GaitFileError) as e:
        load_gait(_rewrite(src, tmp_path / "b.npz", meta_edit=no_speed))
    assert e.value.field == "speed"
    q = gait.phases["flight"].q
    with pytest.raises(GaitFileError) as e:
        load_gait(_rewrite(src, tmp_path / "c.npz", replace={"flight.q": q[:, :4].copy()}))
    assert e.value.field == "flight.q"
    nan_q = q.copy()
    nan_q[3, 1] = np.nan
    with pytest.raises(GaitFileError, match="finite"):
        load_gait(_rewrite(src, tmp_path / "d.npz", replace={"flight.q": nan_q}))


def test_library_covers_the_paper_speeds():
    entries = list_library()
    speeds = [e["speed_cm_s"] for e in entries]
    assert len(speeds) >= 8 and min(speeds) == 0.0 and max(speeds) >= 25.0
    assert 3.2 in speeds and 14.5 in speeds
    assert speeds == sorted(LIBRARY_SPEEDS_CM_S)
    for e in entries:
        assert e["max_collocation_residual"] < 1e-6
    g = load_library_gait(3.2)
    assert g.speed_cm_s == pytest.approx(3.2)
    with pytest.raises(ParameterError, match="speed_cm_s"):
        load_library_gait(13.0)


def test_motor_command_is_periodic_smooth_and_consistent(gait):
    T, tf = gait.period, gait.durations["flight"]
    t = np.linspace(0.0, T, 997, endpoint=False)
    u, ud = gait_motor_command(gait, t)
    u2, ud2 = gait_motor_command(gait, t + 3 * T)
    np.testing.assert_allclose(u2, u, atol=1e-12)
    np.testing.assert_allclose(ud2, ud, atol=1e-12)
    # u' is the derivative of u (central differences), also across the phase switch
    eps = 1e-6
    for tc in (0.3 * tf, tf, tf + 0.5 * gait.durations["stance"], T - 1e-9):
        up, _ = gait_motor_command(gait, tc + eps)
        um, _ = gait_motor_command(gait, tc - eps)
        _, udc = gait_motor_command(gait, tc)
        np.testing.assert_allclose((up - um) / (2 * eps), udc, atol=1e-5)
    # matches the samples
    s = gait.phases["stance"]
    uu, uud = gait_motor_command(gait, s.t[3])
    np.testing.assert_allclose(uu, s.u[3], atol=1e-12)
    np.testing.assert_allclose(uud, s.ud[3], atol=1e-12)
    assert gait_motor_command(gait, 0.1)[0].shape == (2,)


def test_rejects_bare_array_and_corrupt_archives(gait, tmp_path):
    src = save_gait(gait, tmp_path / "g.npz")
    npy = tmp_path / "bare.npz"
    with open(npy, "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(GaitFileError, match="bare array"):
        load_gait(npy)
    obj = _rewrite(src, tmp_path / "obj.npz",
                   replace={"stance.t": np.array([object()] * 3, dtype=object)})
    with pytest.raises(GaitFileError) as e:
        load_gait(obj)
    assert e.value.field in ("path", "stance.t")
    # flip bytes inside one member: the archive opens, the member does not decode
    raw = bytearray(src.read_bytes())
    mid = len(raw) // 2
    raw[mid:mid + 64] = bytes(64)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(bytes(raw))
    with pytest.raises(GaitFileError):
        load_gait(broken)


def test_rejects_samples_that_do_not_sit_on_their_phase(gait, tmp_path):
    src = save_gait(gait, tmp_path / "g.npz")
    with np.load(src, allow_pickle=False) as z:
        t = z["stance.t"]
    shifted = _rewrite(src, tmp_path / "s.npz", replace={"stance.t": t + 0.3})
    with pytest.raises(GaitFileError) as e:
        load_gait(shifted)
    assert e.value.field == "stance.t"
    no_apex = _rewrite(src, tmp_path / "a.npz", meta_edit=lambda m: m["info"].pop("t_apex"))
    with pytest.raises(GaitFileError) as e:
        load_gait(no_apex)
    assert e.value.field == "info.t_apex"
