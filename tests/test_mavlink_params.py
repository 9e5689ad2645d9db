"""The parameter table and store: contents, refusals, persistence, subscriptions."""

from __future__ import annotations

import json
import math
import threading

import pytest

from autopilot import parameters as P

REQUIRED = {"CTL_D0": 2.4, "CTL_D1": 0.6, "CTL_D2": 0.4, "CTL_C1": 2, "CTL_C2": 2, "CTL_RHO_U": 5,
            "CTL_RHO_Q": 5, "CTL_RHO_R": 5, "CTL_GAMMA_A": 1e-3, "GUI_CRUISE_SPD": 1.5, "GUI_LOOKAHEAD": 8,
            "GUI_ACC_RAD": 4, "GUI_R_MAX": 0.12, "GUI_THETA_MAX": 0.35, "LIM_DEPTH_MAX": 100,
            "LIM_PITCH_MAX": 0.8, "FS_NAV_TMO": 0.5, "FS_GCS_TMO": 5, "FS_SP_TMO": 1}


def test_table_contents():
    d = P.defaults()
    for name, value in REQUIRED.items():
        assert d[name] == pytest.approx(value), name
    for p in P.PARAMETERS:
        assert len(p.name) <= 16 and p.name.isascii() and p.name == p.name.upper()
        assert p.min <= p.default <= p.max and p.description
        assert math.isfinite(p.min) and math.isfinite(p.max)


def test_refusals_keep_old_value(tmp_path):
    s = P.ParameterStore(tmp_path)
    assert s.set("CTL_D0", 1.25) == 1.25
    for bad in [math.nan, math.inf, -math.inf, -1.0, 1e9, "1.0", None, True]:
        with pytest.raises(P.ParamError):
            s.set("CTL_D0", bad)
        assert s.get("CTL_D0") == 1.25
    with pytest.raises(P.ParamError, match="integer"):
        s.set("FS_SP_ACTION", 0.5)
    with pytest.raises(P.ParamError, match="unknown"):
        s.set("NOPE", 1)
    with pytest.raises(P.ParamError):
        s.get("NOPE")


def test_persistence_and_bad_file(tmp_path):
    s = P.ParameterStore(tmp_path)
    s.set("GUI_LOOKAHEAD", 10.0)
    s.set("FS_SP_ACTION", 2)
    assert P.ParameterStore(tmp_path).get("GUI_LOOKAHEAD") == 10.0
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]
    # an edited file with a bad value and an unknown name: defaults kept for those, warnings given
    data = json.loads((tmp_path / "params.json").read_text())
    data["values"]["GUI_LOOKAHEAD"] = -5
    data["values"]["OLD_NAME"] = 1
    (tmp_path / "params.json").write_text(json.dumps(data))
    s2 = P.ParameterStore(tmp_path)
    assert s2.get("GUI_LOOKAHEAD") == 8.0 and s2.get("FS_SP_ACTION") == 2.0
    assert len(s2.load_warnings) == 2
    (tmp_path / "params.json").write_text("garbage")
    assert P.ParameterStore(tmp_path).get("CTL_D0") == 2.4


def test_subscribe_and_concurrent_readers(tmp_path):
    s = P.ParameterStore(tmp_path)
    seen = []
    unsub = s.subscribe(lambda n, v: seen.append((n, v)))
    s.subscribe(lambda n, v: 1 / 0)  # a broken subscriber does not break a set
    s.set("CTL_C1", 3.0)
    s.set("CTL_C1", 3.0)  # no change, no call
    unsub()
    s.set("CTL_C1", 4.0)
    assert seen == [("CTL_C1", 3.0)]
    # a snapshot is a snapshot: a set after it leaves it as it was (copy on write, not in place)
    s = P.ParameterStore(None)
    snap = s.values()
    before = dict(snap)
    s.set("CTL_C2", before["CTL_C2"] + 1.0)
    assert dict(snap) == before and s.values()["CTL_C2"] == before["CTL_C2"] + 1.0
    # readers see whole snapshots, each holding a value that was set, while a writer sets
    written = {before["CTL_C2"] + 1.0} | {1.0 + k for k in range(7)}
    stop = threading.Event()
    bad = []

    def reader():
        while not stop.is_set():
            snap = s.values()
            first = snap["CTL_C2"]
            if first not in written or len(snap) != len(P.PARAMETERS) or snap["CTL_C2"] != first:
                bad.append(dict(snap))

    t = threading.Thread(target=reader)
    t.start()
    for i in range(200):
        s.set("CTL_C2", 1.0 + (i % 7))
    stop.set()
    t.join()
    assert not bad


def test_atomic_write_replaces_whole(tmp_path):
    p = tmp_path / "f.json"
    P.atomic_write(p, b"one")
    P.atomic_write(p, b"two")
    assert p.read_bytes() == b"two" and sorted(x.name for x in tmp_path.iterdir()) == ["f.json"]
