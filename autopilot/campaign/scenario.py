"""The scenario a campaign's runs start from: a named one, a scenario YAML file, or a mission file.

Apart from :mod:`.fly` so that :mod:`.spec` can check, when it loads a campaign file, that the
scenario builds, without importing the module that flies the runs.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from autopilot.sim.scenarios import SCENARIOS, Scenario, get_scenario, on_vehicle

#: Guidance defaults a mission file is flown with (the daemon's: 1.5 m/s, 4 m acceptance radius).
MISSION_CRUISE_MPS = 1.5
MISSION_ACCEPTANCE_M = 4.0


def base_scenario(spec) -> Scenario:
    """The scenario every run of ``spec`` (a :class:`.spec.CampaignSpec`) starts from, before its
    sampled inputs: on the campaign's vehicle when it names one."""
    sc = mission_scenario(spec.mission) if spec.mission is not None else get_scenario(spec.scenario or "paper")
    if getattr(spec, "vehicle", None) is not None:
        from autopilot.vehicle_files import load_vehicle

        sc = on_vehicle(sc, load_vehicle(spec.vehicle))
    return sc


def mission_scenario(path: str) -> Scenario:
    """A mission file flown by waypoint guidance from rest at the origin, as the SIL flies it."""
    from mission import formats
    from mission import model as mm

    mission = formats.load(path)
    origin = formats.file_origin(path) or mm.Origin()
    wps = mm.to_waypoints(mission, origin, MISSION_CRUISE_MPS, MISSION_ACCEPTANCE_M)
    base = SCENARIOS["box_mission"]
    rows = [(w.north_m, w.east_m, w.depth_m, w.acceptance_radius_m, w.speed_mps, w.seq) for w in wps]
    settings = {"waypoints": rows, "guidance": {"cruise_speed_mps": MISSION_CRUISE_MPS}}
    return replace(base, name=Path(path).stem, description=f"mission {Path(path).name}", reference_settings=settings)
