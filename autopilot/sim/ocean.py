"""Ocean currents: they live in :mod:`autopilot.world.ocean` (shared with the daemon's scenarios);
imported here for the simulator's callers."""

from autopilot.world.ocean import *  # noqa: F401,F403
from autopilot.world.ocean import NO_CURRENT, Current  # noqa: F401
