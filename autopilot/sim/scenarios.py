"""The named scenarios: they live in :mod:`autopilot.world.scenarios` (the daemon flies their
references too, and does not import the simulator); imported here for the simulator's callers."""

from autopilot.world.scenarios import *  # noqa: F401,F403
from autopilot.world.scenarios import BOX_MISSION, SCENARIOS, Scenario, get_scenario  # noqa: F401
