"""The world a run flies in, shared by the simulators and the daemon: the named scenarios (plant,
start, reference, current) and the ocean's currents. No simulator: the daemon flies a scenario's
reference (``reference_scenario``) without depending on ``autopilot.sim``."""
