"""Batched closed-loop simulator: many in-process runs flown by one compiled (numba) loop.

``prepare(**run_scenario_arguments)`` sets a run up with the harness's own objects (or says why
the compiled loop does not cover it); ``fly(setups)`` flies them together and returns each run's summary
figures, equal to those of :func:`autopilot.sim.harness.run_scenario` bit for bit (pinned by
tests/test_batch_pinning.py). The campaign (``autopilot/campaign/fly.py``) and the single
in-process run use it; docs/guides/campaigns.md describes what it covers and how fast it is.
"""

from .setup import UNCOVERED, RunSetup, prepare
from .simulator import BatchOutcome, fill_result, fly

__all__ = ["UNCOVERED", "BatchOutcome", "RunSetup", "fill_result", "fly", "prepare"]
