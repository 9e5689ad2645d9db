"""MAVSDK 4.x (in-process, a real third-party MAVLink implementation) against the vehicle side."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import MissionItem as RawItem, MissionRawError  # noqa: E402
from mavsdk.plugins.offboard import Offboard  # noqa: E402
from mavsdk.plugins.offboard.offboard import PositionNedYaw, VelocityNedYaw  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402

from autopilot.links.mavlink.server import MavlinkServer, ServerConfig  # noqa: E402
from autopilot.links.mavlink.vehicle import StandaloneVehicle, VehicleMode  # noqa: E402
from mission import formats  # noqa: E402
from mission import model as mm  # noqa: E402
from tests.mavlink_fixtures import Gcs, ServerProcess, mavlink, read_state_mission  # noqa: E402

EXAMPLE = Path(mm.__file__).parent / "examples" / "box.yaml"
ORIGIN = mm.Origin(43.0, 5.0, 0.0)


def to_raw(m: mm.Mission) -> list:
    return [RawItem(seq=i, frame=it.frame, command=it.command, current=1 if i == 0 else 0,
                    autocontinue=int(it.autocontinue), param1=it.param1, param2=it.param2, param3=it.param3,
                    param4=it.param4, x=it.x_int(), y=it.y_int(), z=it.z, mission_type=m.mission_type)
            for i, it in enumerate(m.items)]


def from_raw(items) -> mm.Mission:
    return mm.Mission(tuple(mm.MissionItem.from_int(r.command, r.frame, (r.param1, r.param2, r.param3, r.param4),
                                                    r.x, r.y, r.z, bool(r.autocontinue), r.mission_type)
                            for r in items))


class Sdk:
    def __init__(self, url: str):
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        assert int(self.sdk.add_any_connection(url)) == 0
        self.system = self.sdk.first_autopilot(10.0)
        assert self.system is not None, "MAVSDK found no autopilot"

    def close(self):
        self.sdk.destroy()


@pytest.fixture
def proc(tmp_path):
    with ServerProcess(tmp_path, extra=["--origin", "43,5,0"]) as s:
        yield s


def test_mavsdk_upload_download_param_arm_start(proc):
    sdk = Sdk(f"udpout://127.0.0.1:{proc.port}")
    g = Gcs(proc.url, sysid=77)
    g.connect()
    try:
        box = formats.load(EXAMPLE)
        mr = MissionRaw(sdk.system)
        mr.upload_mission(to_raw(box))
        assert read_state_mission(proc.state_dir).same(box.normalized())
        assert from_raw(mr.download_mission()).same(box.normalized())
        # refused mission (below the depth limit): MAVSDK reports an error, previous mission intact
        deep = mm.Mission(box.items[:2] + (mm.waypoint(1, 1, 300.0),))
        with pytest.raises(MissionRawError):
            mr.upload_mission(to_raw(deep))
        assert from_raw(mr.download_mission()).same(box.normalized())
        # parameters
        p = Param(sdk.system)
        p.set_param_float("GUI_CRUISE_SPD", 1.25)
        assert p.get_param_float("GUI_CRUISE_SPD") == pytest.approx(1.25)
        with pytest.raises(mavsdk.MavsdkError):
            p.set_param_float("GUI_CRUISE_SPD", 50.0)  # out of range: the vehicle keeps 1.25
        assert p.get_param_float("GUI_CRUISE_SPD") == pytest.approx(1.25)
        # arm, start (MAVSDK sends DO_SET_MODE AUTO/MISSION in PX4's encoding)
        Action(sdk.system).arm()
        mr.start_mission()
        g.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
        hb = g.recv("HEARTBEAT", 3, lambda m: m.custom_mode == VehicleMode.MISSION.custom_mode)
        assert hb is not None and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        # running: MAVSDK's upload is DENIED
        with pytest.raises(MissionRawError, match="DENIED|denied"):
            mr.upload_mission(to_raw(deep))
        Action(sdk.system).disarm()
    finally:
        g.close()
        sdk.close()
    assert read_state_mission(proc.state_dir).same(box.normalized())


def test_mavsdk_imports_our_plan_and_uploads_it(proc, tmp_path):
    items = []
    for it in formats.load(EXAMPLE).items:
        if it.command == mm.CMD_NAV_WAYPOINT:
            lat, lon = ORIGIN.to_latlon(it.x, it.y)
            it = mm.MissionItem(16, mm.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0, it.param2, 0, math.nan, lat, lon, -it.z)
        items.append(it)
    m = mm.Mission(tuple(items))
    plan = tmp_path / "box.plan"
    formats.save(m, plan, origin=ORIGIN)
    sdk = Sdk(f"udpout://127.0.0.1:{proc.port}")
    try:
        mr = MissionRaw(sdk.system)
        imported = mr.import_qgroundcontrol_mission(str(plan))
        assert len(imported.mission_items) == len(m)
        mr.upload_mission(imported.mission_items)
        got = from_raw(mr.download_mission())
    finally:
        sdk.close()
    assert got.same(m.normalized())
    wps = mm.to_waypoints(got, ORIGIN, 1.5, 4.0)
    local = mm.to_waypoints(formats.load(EXAMPLE), ORIGIN, 1.5, 4.0)
    assert [c for w in wps for c in (w.north_m, w.east_m, w.depth_m)] == pytest.approx(
        [c for w in local for c in (w.north_m, w.east_m, w.depth_m)], abs=0.02)


def test_mavsdk_offboard_setpoints_reach_guidance(tmp_path):
    v = StandaloneVehicle()
    srv = MavlinkServer(v, ServerConfig(connect="udpin:127.0.0.1:0", state_dir=tmp_path)).start()
    sdk = Sdk(f"udpout://127.0.0.1:{srv.local_port}")
    try:
        Action(sdk.system).arm()
        off = Offboard(sdk.system)
        off.set_position_ned(PositionNedYaw(5.0, -3.0, 8.0, 90.0))
        off.start()
        assert v.mode == VehicleMode.OFFBOARD
        received = []
        t_end = time.monotonic() + 1.0
        last = None
        while time.monotonic() < t_end:
            sp = srv.latest_setpoint()
            if sp is not None and sp is not last:
                received.append(sp)
                last = sp
            time.sleep(0.005)
        assert len(received) >= 15  # MAVSDK streams at about 20 Hz
        sp = received[-1]
        assert sp.type_mask == 2552
        assert (sp.north_m, sp.east_m, sp.depth_m) == pytest.approx((5.0, -3.0, 8.0))
        assert sp.yaw_rad == pytest.approx(math.pi / 2, abs=1e-5) and sp.vn_mps is None
        off.set_velocity_ned(VelocityNedYaw(0.5, 0.0, 0.1, 0.0))
        time.sleep(0.3)
        sp = srv.latest_setpoint()
        assert sp.type_mask == 2503 and sp.north_m is None
        assert (sp.vn_mps, sp.ve_mps, sp.vd_mps) == pytest.approx((0.5, 0.0, 0.1))
        off.stop()
        time.sleep(0.1)
        age0 = srv.setpoint_age()
        time.sleep(0.5)
        assert srv.setpoint_age() >= age0 + 0.45  # the stream stopped: the age grows (daemon holds)
    finally:
        sdk.close()
        srv.stop()
