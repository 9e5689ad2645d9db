"""FS_FENCE_ACT: the geofence failsafe action as a MAVLink parameter, like FS_SP_ACTION and
FS_GCS_ACTION. Set by a ground station over MAVLink (real pymavlink over loopback to the real
server), it changes what the real Pilot does on a breach; its default is ``failsafe.fence_action``."""

from __future__ import annotations

import dataclasses

import pytest

from autopilot.daemon.config import load_config
from autopilot.daemon.params_table import parameter_table
from autopilot.daemon.pilot import FENCE_ACTIONS, Mode, Request
from autopilot.links.mavlink.server import MavlinkServer, ServerConfig
from autopilot.links.mavlink.vehicle import StandaloneVehicle
from tests.mavlink_fixtures import Gcs, mavlink
from tests.test_fence_pilot import CFG, box, first, fly, flight


@pytest.fixture
def link(tmp_path):
    srv = MavlinkServer(StandaloneVehicle((0.0,) * 10),
                        ServerConfig(connect="udpin:127.0.0.1:0", state_dir=tmp_path)).start()
    g = Gcs(f"udpout:127.0.0.1:{srv.local_port}", sysid=42)
    g.connect()
    yield srv, g
    g.close()
    srv.stop()


def param_set(g, name: str, value: float) -> float:
    g.mav.param_set_send(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
    return g.recv("PARAM_VALUE", 2, lambda m: m.param_id == name).param_value


def breach_mode(params) -> Mode:
    """The mode the Pilot (reading ``params``) enters when a leg takes it out of a fence at 20 m north."""
    pilot, plant = flight(box(20.0))
    pilot.params = params
    rows = fly(pilot, plant, 4000, requests=[Request("arm"), Request("start")])
    k = first(rows, lambda r: r[1].failsafe is not None)
    assert rows[k][1].failsafe == "fence" and rows[k][0] > 20.0
    return rows[k][1].mode


def test_setting_fs_fence_act_over_mavlink_changes_the_breach_action(link):
    srv, g = link
    assert srv.params.get("FS_FENCE_ACT") == FENCE_ACTIONS["return"] == 2  # the shipped config's action
    assert breach_mode(srv.params) == Mode.RETURN
    assert param_set(g, "FS_FENCE_ACT", 1) == 1.0
    assert breach_mode(srv.params) == Mode.SURFACE
    assert param_set(g, "FS_FENCE_ACT", 3) == 3.0
    assert breach_mode(srv.params) == Mode.FAILSAFE  # actuators off
    # out of range / not an integer: refused, the last value stays
    g.mav.param_set_send(1, 1, b"FS_FENCE_ACT", 4.0, mavlink.MAV_PARAM_TYPE_REAL32)
    g.mav.param_set_send(1, 1, b"FS_FENCE_ACT", 0.5, mavlink.MAV_PARAM_TYPE_REAL32)
    g.recv("PARAM_VALUE", 2, lambda m: m.param_id == "FS_FENCE_ACT")
    assert srv.params.get("FS_FENCE_ACT") == 3.0


def test_the_parameter_default_is_the_configured_fence_action():
    for action, code in FENCE_ACTIONS.items():
        cfg = load_config(overrides={"failsafe.fence_action": action})
        table = {p.name: p for p in parameter_table(cfg)}
        assert table["FS_FENCE_ACT"].default == code, action
    # without a parameter table the configured action holds
    cfg = dataclasses.replace(CFG, failsafe=dataclasses.replace(CFG.failsafe, fence_action="hold"))
    pilot, plant = flight(box(20.0), cfg)
    rows = fly(pilot, plant, 4000, requests=[Request("arm"), Request("start")])
    assert pilot.params is None and rows[first(rows, lambda r: r[1].failsafe is not None)][1].mode == Mode.HOLD
