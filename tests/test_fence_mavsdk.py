"""MAVSDK (a real third-party MAVLink implementation) uploads a geofence to the vehicle process: the
vehicle stores it as its fence list, a mission that leaves it is refused, MAVSDK downloads it back."""

from __future__ import annotations

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.geofence.geofence import (  # noqa: E402
    Circle, FenceType, Geofence, GeofenceData, Point, Polygon)
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import MissionRawError  # noqa: E402

from mission import fence as geofence  # noqa: E402
from mission import model as mm  # noqa: E402
from mission.client import MissionClient  # noqa: E402
from tests.mavlink_fixtures import ServerProcess  # noqa: E402
from tests.test_mavlink_mavsdk import Sdk, to_raw  # noqa: E402

ORIGIN = mm.Origin(43.0, 5.0, 0.0)
U_AREA = [(0, 0), (100, 0), (100, 40), (20, 40), (20, 60), (100, 60), (100, 100), (0, 100)]


def point(n, e):
    lat, lon = ORIGIN.to_latlon(n, e)
    return Point(lat, lon)


@pytest.fixture
def proc(tmp_path):
    with ServerProcess(tmp_path, extra=["--origin", "43,5,0"]) as s:
        yield s


def test_mavsdk_geofence_is_the_vehicles_fence(proc):
    sdk = Sdk(f"udpout://127.0.0.1:{proc.port}")
    try:
        fence = Geofence(sdk.system)
        data = GeofenceData([Polygon([point(n, e) for n, e in U_AREA], FenceType.INCLUSION)],
                            [Circle(point(10, 90), 5.0, FenceType.EXCLUSION)])
        fence.upload_geofence(data)
        with MissionClient(proc.url, timeout_s=0.5, retries=4) as c:
            stored = c.download(mm.MISSION_TYPE_FENCE)
        zones = geofence.from_mission(stored, ORIGIN).zones
        assert [(z.inclusion, len(z.vertices)) for z in zones] == [(True, 8), (False, 0)]
        g = geofence.Geofence(zones)
        assert g.breach(50, 50) is not None and g.breach(10, 90) is not None and g.breach(90, 90) is None
        mr = MissionRaw(sdk.system)
        inside = mm.Mission((mm.waypoint(10, 10, 5), mm.waypoint(90, 10, 5)))
        mr.upload_mission(to_raw(inside))
        with pytest.raises(MissionRawError):   # across the notch
            mr.upload_mission(to_raw(mm.Mission((mm.waypoint(90, 20, 5), mm.waypoint(90, 80, 5)))))
        back = fence.download_geofence()
        assert len(back.polygons) == 1 and len(back.polygons[0].points) == 8 and len(back.circles) == 1
        assert back.circles[0].radius == pytest.approx(5.0)
    finally:
        sdk.close()
