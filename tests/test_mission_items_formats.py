"""YAML, WPL and .plan files of the flown mission items (holds, pass radius, loiters, delay, jump)."""

import math

import pytest

from mission import formats
from mission import model as mm

YAML = """
format: auv-mission/1
items:
  - speed: 1.2
  - waypoint: {north: 40, east: 0, depth: 5, radius: 8, hold: 20}
  - waypoint: {north: 40, east: 60, depth: 5, pass: -6}
  - loiter: {north: 0, east: 80, depth: 5, radius: 20, turns: 2}
  - loiter: {north: 0, east: 80, depth: 5, radius: -20, time: 60}
  - loiter: {lat: 43.001, lon: 5.001, depth: 5}
  - delay: 10
  - jump: {to: 1, repeat: 2}
  - return: true
"""


def test_yaml_items_mean_what_mavlink_says():
    m = formats.parse_yaml(YAML)
    c = [it.command for it in m.items]
    assert c == [178, 16, 16, 18, 19, 17, 93, 177, 20]
    assert m.items[1].param1 == 20.0 and m.items[1].param2 == 8.0
    assert m.items[2].param3 == -6.0
    assert (m.items[3].param1, m.items[3].param3) == (2.0, 20.0)
    assert (m.items[4].param1, m.items[4].param3) == (60.0, -20.0)
    assert m.items[5].frame == mm.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and m.items[5].z == -5.0
    assert m.items[6].param1 == 10.0 and (m.items[7].param1, m.items[7].param2) == (1.0, 2.0)
    mm.validate_mission(m, mm.MissionLimits(origin=mm.Origin(43.0, 5.0)))


@pytest.mark.parametrize("fmt", formats.FORMATS)
def test_items_round_trip_every_format(fmt):
    m = formats.parse_yaml(YAML)
    back = formats.parse(formats.format_as(m, fmt), fmt)
    assert back.same(m)
    if fmt == "yaml":  # written in the readable forms, not as raw items
        assert "raw" not in formats.format_yaml(m)


@pytest.mark.parametrize("text, where", [
    ("- loiter: {north: 0, east: 1, depth: 2, turns: 1, time: 3}", "turns or time"),
    ("- jump: {repeat: 2}", "jump: {to"),
    ("- delay: soon", "'delay' must be a number"),
    ("- loiter: {north: 0, east: 1, depth: 2, spin: 3}", "unknown loiter keys"),
])
def test_bad_yaml_items_say_where(text, where):
    with pytest.raises(formats.FormatError, match="item 0") as ei:
        formats.parse_yaml("items:\n  " + text + "\n")
    assert where in str(ei.value)


def test_nan_pass_radius_is_a_plain_waypoint():
    it = mm.MissionItem(16, 1, 0, 4, math.nan, math.nan, 1, 2, 3)
    assert formats.parse_yaml(formats.format_yaml(mm.Mission((it,)))).same(it and mm.Mission((it,)))
