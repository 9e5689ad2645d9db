"""The daemon's start-up heap leaves the garbage collector's generations (autopilot/daemon/cli.py)."""

import gc

from autopilot.daemon.cli import freeze_start_up_heap


def test_objects_alive_at_start_up_are_out_of_every_generation():
    """A full collection in flight scans what the generations hold: the start-up state (here a
    stand-in of nested lists, as the modules and links are) must not be among it."""
    start_up_state = [[k] for k in range(1000)]
    gc.unfreeze()  # what an earlier test froze counts as start-up state too
    try:
        frozen = freeze_start_up_heap()
        assert frozen >= len(start_up_state)
        in_generations = {id(o) for o in gc.get_objects()}
        assert id(start_up_state) not in in_generations
        assert not any(id(item) in in_generations for item in start_up_state)
        made_in_flight = [[1.0]]
        assert id(made_in_flight) in {id(o) for o in gc.get_objects()}  # new objects are collected as ever
    finally:
        gc.unfreeze()
