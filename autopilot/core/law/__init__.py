"""The closed-loop law, compiled: the one implementation of the controller's equations.

Every equation of the control law lives here once, as numba ``@njit`` functions of plain floats
and float64 arrays: the virtual controls (the paper's and with a current estimate), the torque
laws and their regressors, the adaptation with projection, dead zone and leakage, the current
estimate's update law, the reference vehicle, the python plant, and the allocation's float paths.
The daemon's tick (through :class:`autopilot.core.controller.AdaptiveController`, a thin facade),
the in-process harness and the batched campaign simulator call these same functions; nothing
else computes them.

Numerics: IEEE-754 without fast-math (no reassociation, no fused multiply-add), libm for the
transcendental functions, and CPython's ``float ** y`` as libm ``pow`` (:data:`py_pow`), so a
compiled step gives the floats the Python code it replaced gave (``tests/test_golden_traces.py``).

Modules: :mod:`.numerics` (pow, wrap), :mod:`.kinematics` (error coordinates, virtual controls),
:mod:`.torque` (torque laws, adaptation, current estimate), :mod:`.plant` (vehicle model, RK4,
reference torques), :mod:`.allocation` (the allocation's closed-form paths).
"""
