""".plan geoFence / rallyPoints: parsed, written and round-tripped; ``auv-mission`` uploads a .plan's
fence, rally and mission to a real vehicle process and downloads them back; ``survey``, ``validate``
and ``plot`` from the command line."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mission import formats
from mission import model as mm
from mission import plan_fence
from tests.mavlink_fixtures import ServerProcess

ORIGIN = mm.Origin(43.0, 5.0, 0.0)


def tool(*args, timeout=60):
    exe = shutil.which("auv-mission", path=str(Path(sys.executable).parent))
    cmd = [exe] if exe else [sys.executable, "-m", "mission.cli"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, timeout=timeout)


def ll(n, e):
    return list(ORIGIN.to_latlon(n, e))


def qgc_plan(mission_ne=((20, 20), (180, 20), (180, 120)), depth=5.0) -> dict:
    """A .plan as QGroundControl writes one: a mission, an inclusion polygon, an exclusion circle, two
    rally points and a breach return point."""
    items = [{"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": k + 1, "frame": 3,
              "params": [0, 0, 0, None, *ll(n, e), -depth]} for k, (n, e) in enumerate(mission_ne)]
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 12, "vehicleType": 12, "cruiseSpeed": 1.5, "hoverSpeed": 1.5,
                    "plannedHomePosition": [43.0, 5.0, 0.0], "items": items},
        "geoFence": {"version": 2, "breachReturn": [*ll(10, 10), 0.0],
                     "polygons": [{"version": 1, "inclusion": True,
                                   "polygon": [ll(0, 0), ll(200, 0), ll(200, 150), ll(0, 150)]}],
                     "circles": [{"version": 1, "inclusion": False,
                                  "circle": {"center": ll(100, 75), "radius": 10.0}}]},
        "rallyPoints": {"version": 2, "points": [[*ll(5, 5), 0.0], [*ll(195, 145), -2.0]]},
    }


def test_a_qgc_plan_parses_to_fence_and_rally_lists():
    fence, rally = plan_fence.parse_sections(json.dumps(qgc_plan()))
    cmds = [it.command for it in fence.items]
    assert cmds == [5001] * 4 + [5004, 5000] and fence.mission_type == mm.MISSION_TYPE_FENCE
    assert all(it.param1 == 4 for it in fence.items[:4]) and fence.items[4].param1 == 10.0
    assert [it.command for it in rally.items] == [5100, 5100] and rally.items[1].z == -2.0
    limits = mm.MissionLimits(origin=ORIGIN)
    assert mm.mission_problems(fence, limits) == [] and mm.mission_problems(rally, limits) == []


def test_round_trip_through_plan_text():
    fence, rally = plan_fence.parse_sections(json.dumps(qgc_plan()))
    mission = formats.parse_plan(json.dumps(qgc_plan()))
    text = plan_fence.format_plan(mission, fence, rally, ORIGIN)
    f2, r2 = plan_fence.parse_sections(text)
    assert f2.same(fence) and r2.same(rally) and formats.parse_plan(text).same(mission)
    doc = json.loads(text)
    assert doc["geoFence"]["circles"][0]["inclusion"] is False and doc["geoFence"]["version"] == 2
    # local-frame fence items are written as lat/lon from the plan's home
    local = mm.mission_of([mm.MissionItem(5003, mm.MAV_FRAME_LOCAL_NED, 50, 0, 0, 0, 100, 0, 0)], 1)
    back, _ = plan_fence.parse_sections(plan_fence.format_plan(mission, local, mm.Mission((), 2), ORIGIN))
    assert ORIGIN.to_ne(back.items[0].x, back.items[0].y) == pytest.approx((100, 0), abs=0.01)


@pytest.mark.parametrize("bad, where", [
    ({"polygons": [{"inclusion": True, "polygon": [[43, 5], [43.1, 5]]}]}, "at least 3"),
    ({"polygons": [{"inclusion": "yes", "polygon": [[43, 5], [43.1, 5], [43, 5.1]]}]}, "inclusion"),
    ({"circles": [{"inclusion": True, "circle": {"center": [43, 5], "radius": None}}]}, "radius"),
])
def test_bad_sections_name_where(bad, where):
    doc = qgc_plan()
    doc["geoFence"] = bad
    with pytest.raises(formats.FormatError, match=where):
        plan_fence.parse_sections(json.dumps(doc))


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with ServerProcess(tmp_path_factory.mktemp("plan_state"), extra=["--origin", "43,5,0"]) as s:
        yield s


def test_upload_a_plan_with_fence_and_rally_and_download_it_back(server, tmp_path):
    src = tmp_path / "site.plan"
    src.write_text(json.dumps(qgc_plan()))
    r = tool("upload", src, "--connect", server.url, "-q")
    assert r.returncode == 0, r.stderr
    assert "fence 6 items, rally 2 points" in r.stdout
    back = tmp_path / "back.plan"
    r = tool("download", "-o", back, "--connect", server.url, "-q")
    assert r.returncode == 0, r.stderr
    f0, r0 = plan_fence.parse_sections(src.read_text())
    f1, r1 = plan_fence.parse_sections(back.read_text())
    assert f1.same(f0.normalized()) and r1.same(r0.normalized())
    assert formats.load(back).same(formats.load(src).normalized())


def test_upload_refuses_a_plan_whose_mission_leaves_its_own_fence(server, tmp_path):
    ok = tmp_path / "ok.plan"
    ok.write_text(json.dumps(qgc_plan()))
    assert tool("upload", ok, "--connect", server.url, "-q").returncode == 0
    out = tmp_path / "out.plan"
    out.write_text(json.dumps(qgc_plan(mission_ne=((20, 20), (260, 20)))))
    r = tool("upload", out, "--connect", server.url, "-q")
    assert r.returncode == 1 and "item 1 outside fence" in r.stderr, r.stderr
    # the fence of the refused plan went first (it is the new site's), the mission stayed
    r = tool("download", "--connect", server.url, "-q")
    assert r.returncode == 0 and r.stdout.count("waypoint") == 3
    r = tool("validate", out)
    assert r.returncode == 1 and "fence: outside the inclusion polygon" in r.stderr


def test_survey_files_by_extension_validate_and_plot(tmp_path):
    args = ["survey", "--polygon", "0,0 200,0 200,150 0,150", "--spacing", 25, "--depth", 5, "--repeat", 2]
    for ext in ("yaml", "txt", "plan"):
        r = tool(*args, "-o", tmp_path / f"s.{ext}")
        assert r.returncode == 0, r.stderr
        assert "6 lines x 2" in r.stdout
    m = [formats.load(tmp_path / f"s.{ext}") for ext in ("yaml", "txt", "plan")]
    assert m[0].same(m[1]) and m[0].same(m[2]) and m[0].items[-1].command == 177
    r = tool(*args, "--fence-margin", 20, "-o", tmp_path / "f.plan")
    assert r.returncode == 0, r.stderr
    r = tool("validate", tmp_path / "f.plan")
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    png = tmp_path / "f.png"
    r = tool("plot", tmp_path / "f.plan", "-o", png)
    assert r.returncode == 0, r.stderr
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    green = (img[..., 1] > 0.5) & (img[..., 0] < 0.3) & (img[..., 2] < 0.3)   # the fence (tab:green)
    assert img.shape[0] > 300 and green.sum() > 500
    assert tool(*args, "--fence-margin", 20, "-o", tmp_path / "f.yaml").returncode == 1


def purple_pixels(png) -> int:
    """Pixels of the survey polygon's colour (tab:purple, #9467bd, its line) in a PNG."""
    import matplotlib.image as mpimg

    img = mpimg.imread(png)[..., :3]
    return int((abs(img - (0x94 / 255, 0x67 / 255, 0xBD / 255)).max(axis=-1) < 0.06).sum())


def test_survey_plot_draws_the_operators_polygon(tmp_path):
    from mission import plot, survey_file

    polygon = [(0.0, 0.0), (180.0, -20.0), (240.0, 90.0), (120.0, 160.0), (10.0, 120.0)]   # not the lines' hull
    text = " ".join(f"{n:g},{e:g}" for n, e in polygon)
    out = tmp_path / "s.yaml"
    assert tool("survey", "--polygon", text, "--spacing", 30, "--depth", 5, "-o", out).returncode == 0
    assert survey_file.load_polygon(out) == polygon   # the file keeps it
    fig = plot.mission_figure(formats.load(out), mm.Mission((), mm.MISSION_TYPE_FENCE), mm.Origin(),
                              polygon=survey_file.load_polygon(out))
    lines = [ln for ln in fig.axes[0].lines if ln.get_label() == "survey polygon"]
    assert len(lines) == 1
    ring = polygon + polygon[:1]
    assert list(lines[0].get_xdata()) == [e for _, e in ring] and list(lines[0].get_ydata()) == [n for n, _ in ring]
    # the command draws it: its colour is in the PNG, and not in the plot of the same items without it
    r = tool("plot", out, "-o", tmp_path / "s.png")
    assert r.returncode == 0, r.stderr
    formats.save(formats.load(out), tmp_path / "plain.yaml")
    assert tool("plot", tmp_path / "plain.yaml", "-o", tmp_path / "plain.png").returncode == 0
    assert purple_pixels(tmp_path / "s.png") > 300 and purple_pixels(tmp_path / "plain.png") == 0
    # a broken polygon is refused, naming the file and the key
    out.write_text(out.read_text().replace("  - [10.0, 120.0]\n", "  - [10.0]\n"))
    r = tool("plot", out, "-o", tmp_path / "bad.png")
    assert r.returncode == 1 and f"{out}: survey.polygon" in r.stderr, r.stderr


def test_a_flown_surveys_plan_view_draws_its_polygon_too(tmp_path):
    from autopilot.sim.plots import write_plots

    track = [(n, 10.0, 5.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0) for n in range(0, 100, 5)]
    args = ([0.1 * k for k in range(len(track))], track, track, [(0.0, 0.0, 0.0)] * len(track), [])
    (tmp_path / "with").mkdir()
    (tmp_path / "without").mkdir()
    write_plots(*args, tmp_path / "with", polygon=[(0.0, 0.0), (100.0, 0.0), (100.0, 40.0), (0.0, 40.0)])
    write_plots(*args, tmp_path / "without")
    assert purple_pixels(tmp_path / "with/trajectory_plan.png") > 300
    assert purple_pixels(tmp_path / "without/trajectory_plan.png") == 0


def test_validate_warns_about_a_leg_it_cannot_turn_into(tmp_path):
    f = tmp_path / "tight.yaml"
    f.write_text("items:\n" + "".join(f"  - waypoint: {{north: {n}, east: {e}, depth: 5}}\n"
                                      for n, e in [(0, 0), (200, 0), (200, 25), (0, 25)]))
    r = tool("validate", f)
    assert r.returncode == 0 and "warning: item 2: leg of 25 m after a 90 degree turn" in r.stderr, r.stderr


def test_convert_keeps_the_sections_between_plans_and_says_when_it_cannot(tmp_path):
    src = tmp_path / "site.plan"
    src.write_text(json.dumps(qgc_plan()))
    r = tool("convert", src, tmp_path / "copy.plan")
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    f0, r0 = plan_fence.parse_sections(src.read_text())
    f1, r1 = plan_fence.parse_sections((tmp_path / "copy.plan").read_text())
    assert f1.same(f0) and r1.same(r0)
    assert json.loads((tmp_path / "copy.plan").read_text())["mission"]["plannedHomePosition"] == [43.0, 5.0, 0.0]
    r = tool("convert", src, tmp_path / "m.yaml")
    assert r.returncode == 0 and "fence (6 items) and rally (2 points) not kept" in r.stderr, r.stderr
