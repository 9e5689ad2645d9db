"""The batched simulator's loop is pinned to the harness's: bit for bit at random states (plant
and reference steps, the heading wrap, the saturated allocation) and over whole runs (every
summary figure of ``run_scenario``, and campaign rows). The controller itself is one compiled
implementation (``autopilot/core/law``) that both loops call, so it needs no pinning of its own.

Equality is exact (``==`` on floats), stricter than the 1e-9 relative the issue asks for: the
kernels keep the scalar operation order and call the same libm, so nothing is allowed to drift.
"""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest

from autopilot.campaign.fly import METRICS, fly_chunk, fly_run
from autopilot.campaign.spec import spec_from_dict
from autopilot.core.allocation import ActuatorLayout, Thruster, default_layout
from autopilot.core.controller import ControllerGains
from autopilot.core.dynamics import PythonPlant
from autopilot.core.params import VehicleParams
from autopilot.core.virtual_controls import wrap_angle
from autopilot.core.law import numerics as law_numerics
from autopilot.core.law import plant as law_plant
from autopilot.sim import batch
from autopilot.sim.batch.setup import reference_row
from autopilot.sim.harness import run_scenario
from autopilot.sim.ocean import Current
from autopilot.sim.scenarios import get_scenario

NOMINAL = VehicleParams()

#: columns that say which loop flew a row, not what the flight did
LOOP_COLUMNS = ("simulator", "steps_in_python")


def coupled_layout() -> ActuatorLayout:
    """The default layout with a weaker bow lateral thruster: no closed form, the active-set solver."""
    thr = list(default_layout().thrusters)
    thr[3] = Thruster("bow_lateral", thr[3].position, thr[3].direction, -3000.0, 3000.0)
    layout = ActuatorLayout(thrusters=tuple(thr))
    assert layout._linear.axis is None
    return layout


def random_state(rng: random.Random, pitch: float = 0.6) -> tuple[float, ...]:
    return (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-10, 60), rng.uniform(-pitch, pitch),
            rng.uniform(-7, 7), rng.uniform(-2, 12), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3),
            rng.uniform(-0.3, 0.3))


def params_row(p: VehicleParams) -> np.ndarray:
    return np.array([getattr(p, n) for n in p.names()], dtype=float)


def test_plant_step_equals_the_python_plant_at_random_states_torques_and_currents():
    rng = random.Random(5)
    wk = np.zeros((5, 10))
    for _ in range(300):
        p = replace(NOMINAL, m11=NOMINAL.m11 * rng.uniform(0.7, 1.3), d66=NOMINAL.d66 * rng.uniform(0.7, 1.3))
        state, tau = random_state(rng), tuple(rng.uniform(-9000, 9000) for _ in range(3))
        cur = (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0.0)
        plant = PythonPlant(p, state)
        plant.set_inputs(tau, cur)
        s = np.array(state)
        law_plant.plant_step(s, *tau, params_row(p), *cur, 0.01, 4, wk)
        assert s.tolist() == list(plant.step(0.01))


@pytest.mark.parametrize("name", ["paper", "line", "helix"])
def test_reference_steps_equal_the_virtual_vehicle_across_the_paper_switch(name):
    sc = get_scenario(name)
    ref = sc.make_reference(max_step=0.01)
    sd, t = np.array(ref.sd), ref.time
    rc, p = np.array(reference_row(ref)), params_row(sc.nominal)
    wk, sdd = np.zeros((5, 10)), np.zeros(10)
    for k in range(16000):  # 160 s: past the paper law's switch at 150 s
        sample = ref.sample()
        law_plant.ref_rate(t, sd, p, rc, np.zeros((0, 2)), t, sdd)
        assert sdd.tolist() == list(sample.sd_dot), k
        ref.advance(0.01)
        wk[0] = sdd  # every other step, the first sub-step reuses the sample's rate (as the batch does)
        t = law_plant.ref_step(sd, t, p, rc, np.zeros((0, 2)), 0.01, 1, wk, k % 2 == 0)
        assert (sd.tolist(), t) == (list(ref.sd), ref.time), k


def test_heading_wrap_equals_math_remainder():
    rng = random.Random(7)
    values = [rng.uniform(-40, 40) for _ in range(20000)] + [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0]
    assert [law_numerics.wrap_angle(v) for v in values] == [wrap_angle(v) for v in values]


SUMMARY_KEYS = ("duration_s", "steps", *(m for m in METRICS if m not in LOOP_COLUMNS))

WHOLE_RUNS = {
    "paper": dict(scenario="paper", duration=60.0),
    "unsaturated, line": dict(scenario="line", controller="unsaturated", duration=20.0, estimate_factor=1.5),
    "current, offsets, plant factors": dict(
        scenario=replace(get_scenario("paper"), plant=replace(NOMINAL, m11=1300.0, d11=20.0),
                         vehicle_initial_state=(10.0, 80.0, 5.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
        duration=30.0, current=Current(0.3, 120.0), estimate_factor=1.8),
    "actuator limits, saturating": dict(scenario="paper", duration=15.0, actuator_limits=True, actuator_aware=False,
                                        estimate_factor=2.0),
    "actuator limits, saturating, coupled layout": dict(scenario="paper", duration=15.0, actuator_limits=True,
                                                        actuator_aware=False, estimate_factor=2.0,
                                                        layout=coupled_layout()),
    "actuator-aware, saturating": dict(
        scenario=replace(get_scenario("paper"), vehicle_initial_state=(20.0, 60.0, 0.0, 0.0, 2.5, 0.0, 0.0, 0.0, 0.0, 0.0)),
        duration=15.0, actuator_limits=True, estimate_factor=2.0),
}


@pytest.mark.parametrize("case", list(WHOLE_RUNS))
def test_whole_runs_give_the_harness_summary_bit_for_bit(case):
    kwargs = WHOLE_RUNS[case]
    setup = batch.prepare(**kwargs)
    assert isinstance(setup, batch.RunSetup), setup
    (outcome,), _ = batch.fly([setup])
    scalar = run_scenario(**kwargs, simulator="scalar").summary
    assert not outcome.failed
    assert {k: outcome.summary[k] for k in SUMMARY_KEYS} == {k: scalar[k] for k in SUMMARY_KEYS}


@pytest.mark.parametrize("case", ["actuator limits, saturating", "actuator limits, saturating, coupled layout",
                                  "actuator-aware, saturating"])
def test_the_saturating_runs_saturate(case):
    """So the kernels' closed form (default layout) and the PENDING path (Python's active-set
    solver: coupled layout, or actuator-aware) are what the whole-run pinning compares."""
    res = run_scenario(**WHOLE_RUNS[case], simulator="scalar")
    assert res.saturated_steps > 0
    if case.startswith("actuator-aware"):
        assert res.summary["adaptation_frozen_steps"] > 0  # and the scalar controller's freeze


def test_a_decoupled_layout_keeps_its_saturated_steps_in_the_kernels_and_a_coupled_one_does_not():
    from autopilot.sim.batch import closed_loop as cl
    from autopilot.sim.batch.simulator import Batch

    for case, in_kernels in (("actuator limits, saturating", True),
                             ("actuator limits, saturating, coupled layout", False)):
        b = Batch([batch.prepare(**WHOLE_RUNS[case])])
        b.run()
        kernel_steps, python_steps = int(b.ints[0, cl.I_SAT]), int(b.saturated[0])
        assert (kernel_steps > 0, python_steps > 0) == (in_kernels, not in_kernels), case
        assert kernel_steps + python_steps == run_scenario(**WHOLE_RUNS[case], simulator="scalar").saturated_steps


CAMPAIGN = {"runs": 6, "seed": 4, "scenario": "paper", "duration_s": 8.0, "name": "batch-pin",
            "controller": {"actuator_aware": "off"},
            "inputs": {"estimate_factor": {"uniform": [0.4, 2.0]}, "current_speed_mps": {"uniform": [0.0, 0.3]},
                       "current_direction_deg": {"uniform": [0.0, 360.0]},
                       "offset_north_m": {"uniform": [-30.0, 30.0]}, "heading_error_deg": {"uniform": [-180, 180]},
                       "plant_factors": {"m11": {"uniform": [0.8, 1.2]}},
                       "nav_sigma": {"x": 0.002, "psi": {"loguniform": [1.0e-4, 1.0e-2]}},
                       "actuator_limits": {"choice": [True, False]}}}


def test_campaign_rows_of_the_batch_equal_the_scalar_rows():
    spec = spec_from_dict(CAMPAIGN)
    rows = fly_chunk(spec, list(range(spec.runs)))
    assert [r["simulator"] for r in rows] == ["batch"] * spec.runs
    for row in rows:
        scalar = fly_run(spec, row["run_id"])
        assert scalar["simulator"] == "scalar"
        assert {k: v for k, v in row.items() if k not in LOOP_COLUMNS} == {k: v for k, v in scalar.items() if k not in LOOP_COLUMNS}


def test_actuator_aware_campaign_rows_equal_the_scalar_rows():
    spec = spec_from_dict({**CAMPAIGN, "controller": {"actuator_aware": "on"}})
    rows = fly_chunk(spec, list(range(spec.runs)))
    assert [r["simulator"] for r in rows] == ["batch"] * spec.runs
    for row in rows:
        scalar = fly_run(spec, row["run_id"])
        assert {k: v for k, v in row.items() if k not in LOOP_COLUMNS} == {k: v for k, v in scalar.items() if k not in LOOP_COLUMNS}


def test_uncovered_options_are_named_and_left_to_the_harness():
    assert batch.prepare("paper", plant="fmu") == "plant other than 'python'"
    assert batch.prepare("paper", derivative_mode="central") == "derivative_mode 'central'"
    assert batch.prepare("box_mission") == "waypoint guidance"
    # what the daemon ships is covered: current compensation, the pre-filter, thruster dynamics
    spec = spec_from_dict({**CAMPAIGN, "controller": {"current_compensation": True, "gains": {"nav_filter_bw": 4.0}},
                           "runs": 2})
    assert [r["simulator"] for r in fly_chunk(spec, [0, 1])] == ["batch", "batch"]


def test_a_gain_the_batch_does_not_know_sends_the_run_to_the_harness(monkeypatch):
    from autopilot.sim.batch import setup

    assert isinstance(batch.prepare("paper", gains=ControllerGains(nav_latency_s=0.05)), batch.RunSetup)
    monkeypatch.setattr(setup, "KNOWN_GAINS", setup.KNOWN_GAINS - {"nav_latency_s"})  # as if it were new
    assert "nav_latency_s" in batch.prepare("paper", gains=ControllerGains(nav_latency_s=0.05))
    assert isinstance(batch.prepare("paper", gains=ControllerGains(steering_share=0.5)), batch.RunSetup)
