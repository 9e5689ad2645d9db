"""Two failsafes at once, on the real Pilot (controller, guidance, allocation): for every pair of
causes, tripped in either order or in the same tick, the one of higher precedence
(pilot.FAILSAFE_PRECEDENCE, the table in docs/guides/daemon.md) is the one that acts at the end.

The causes are made for real: no nav sample (nav_lost), nav back after that (the controlled
surfacing, ``nav_back``), a tick that raised (``Pilot.recover``, as the daemon calls it), a non-finite
nav value (the controller refuses it), an actuator fault (as the DroneCAN link reports one), the depth limit, a position outside the fence, loop overruns,
a silent ground station, a silent setpoint stream in GUIDED.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import pytest

from autopilot.daemon.config import load_config
from autopilot.daemon.pilot import FAILSAFE_PRECEDENCE, GroundInputs, Mode, Pilot, Request
from mission import model as mm

BASE = load_config()
CFG = dataclasses.replace(BASE, failsafe=dataclasses.replace(BASE.failsafe, gcs_lost="surface"),
                          limits=dataclasses.replace(BASE.limits, max_depth_m=20.0))
DT = 1.0 / CFG.loop.rate_hz
FENCE = mm.mission_of([mm.MissionItem(mm.CMD_NAV_FENCE_CIRCLE_INCLUSION, mm.MAV_FRAME_LOCAL_NED, 50.0)],
                      mm.MISSION_TYPE_FENCE)
#: the label and the mode each cause leaves the vehicle in when it is the one that acts
ACTS = {"nav_lost": ("nav_lost", Mode.FAILSAFE), "nav_back": ("nav_lost", Mode.SURFACE),
        "internal_error": ("internal_error", Mode.FAILSAFE), "controller_error": ("controller_error", Mode.FAILSAFE),
        "actuator_fault": ("actuator_fault", Mode.SURFACE),
        "limit_exceeded": ("limit_exceeded", Mode.SURFACE), "fence": ("fence", Mode.RETURN),
        "overrun": ("overrun", Mode.HOLD), "gcs_lost": ("gcs_lost", Mode.SURFACE),
        "setpoint_lost": ("setpoint_lost", Mode.HOLD)}
END = 60  # ticks


def fly(starts: dict[str, int]) -> tuple[str | None, Mode]:
    """GUIDED at 10 m north, 5 m deep; each cause in ``starts`` begins at its tick and lasts (nav_lost
    to the end, nav_back for 3 ticks, internal_error is one tick that raised). The final failsafe, mode."""
    pilot = Pilot(CFG)
    pilot.set_fence(FENCE)
    out = None
    for k in range(END):
        on = {c for c, k0 in starts.items() if k >= k0}
        if "internal_error" in on and k == starts["internal_error"]:
            out = pilot.recover(k * DT)
            continue
        nav_gone = "nav_lost" in on or ("nav_back" in on and k < starts["nav_back"] + 3)
        state = [80.0 if "fence" in on else 10.0, 0.0, 25.0 if "limit_exceeded" in on else 5.0,
                 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, math.nan if "controller_error" in on else 0.0]
        inputs = GroundInputs(gcs_age_s=100.0 if "gcs_lost" in on else 0.0,
                              setpoint_age_s=5.0 if "setpoint_lost" in on else 0.0,
                              actuator_fault="ESC 2 silent" if "actuator_fault" in on else None)
        requests = [Request("arm"), Request("mode", Mode.GUIDED)] if k == 0 else ()
        out = pilot.tick(k * DT, None if nav_gone else state, 0.0, inputs, requests,
                         overrun="overrun" in on)
    return out.failsafe, out.mode


PAIRS = list(itertools.combinations(FAILSAFE_PRECEDENCE, 2))  # (lower, higher): the tuple is lowest first


@pytest.mark.parametrize("low,high", PAIRS, ids=[f"{a}+{b}" for a, b in PAIRS])
def test_the_higher_of_two_failsafes_acts_in_any_order(low, high):
    assert FAILSAFE_PRECEDENCE.index(low) < FAILSAFE_PRECEDENCE.index(high)
    alone = fly({high: 10})
    assert alone == ACTS[high], f"{high} alone"
    for order, starts in (("lower first", {low: 10, high: 30}), ("higher first", {high: 10, low: 30}),
                          ("same tick", {low: 10, high: 10})):
        assert fly(starts) == ACTS[high], f"{low} and {high}, {order}"


def test_the_fence_acts_during_the_setpoint_failsafe():
    """The report's case: HOLD after the setpoint stream was lost, then moved outside the fence."""
    assert fly({"setpoint_lost": 10}) == ACTS["setpoint_lost"]
    assert fly({"setpoint_lost": 10, "fence": 30}) == ACTS["fence"]


def test_the_guide_has_a_row_for_every_pair_naming_the_one_that_acts():
    from pathlib import Path

    guide = (Path(__file__).parent.parent / "docs" / "guides" / "daemon.md").read_text(encoding="utf-8")
    for low, high in PAIRS:
        assert f"| `{high}` + `{low}` | `{high}` |" in guide, (low, high)
