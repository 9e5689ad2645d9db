"""Vehicle files: the shipped ones, their selection (auv-sim, campaign, daemon) and their errors."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import fields

import numpy as np
import pytest
import yaml

from autopilot.core.allocation import default_layout
from autopilot.core.controller import ControllerGains
from autopilot.core.guidance import GuidanceSettings
from autopilot.core.params import ConfigError, VehicleParams
from autopilot.daemon.config import load_config
from autopilot.sim.harness import run_scenario
from autopilot.vehicle_files import VEHICLES_DIR, load_vehicle, vehicle_names


def test_the_shipped_vehicles():
    assert vehicle_names() == ["paper", "remus100"]
    remus = load_vehicle("remus100")
    assert remus.has_plant_actuators and [f.name for f in remus.actuators.fins] == [
        f.name for f in remus.plant_actuators.fins]
    assert load_vehicle(VEHICLES_DIR / "remus100.yaml") == remus  # by path as by name


def test_paper_yaml_is_todays_vehicle_value_for_value():
    v = load_vehicle("paper")
    assert v.nominal == VehicleParams() and v.plant == VehicleParams()
    assert v.actuators == default_layout() and v.gains == ControllerGains()
    assert not v.has_plant_actuators and v.thruster_time_constant_s == 0.0 and not any(v.thruster_rate_limit)
    guidance = GuidanceSettings(**v.guidance)
    assert guidance == GuidanceSettings()
    defaults = load_config()
    assert defaults.vehicle == v.nominal and defaults.actuators == v.actuators
    assert {f.name: getattr(defaults.guidance, f.name) for f in fields(guidance)} == {
        f.name: getattr(guidance, f.name) for f in fields(guidance)}


@pytest.mark.parametrize("scenario, limits", [("line", True), ("box_mission", False)])
def test_flying_the_paper_file_is_bit_identical_to_flying_without_one(scenario, limits):
    a = run_scenario(scenario, duration=8.0, actuator_limits=limits, record_estimates=False)
    b = run_scenario(scenario, duration=8.0, actuator_limits=limits, record_estimates=False, vehicle="paper")
    assert a.states == b.states and a.taus == b.taus and a.applied == b.applied and a.refs == b.refs


def test_the_remus_flies_its_own_plant_fins_in_python_and_in_the_fmu():
    kw = dict(duration=4.0, actuator_limits=True, record_estimates=False, vehicle="remus100")
    py = run_scenario("line", plant="python", **kw)
    fmu = run_scenario("line", plant="fmu", **kw)
    assert np.max(np.abs(np.subtract(py.states, fmu.states))) < 1e-9
    assert py.summary["peak_fin_angle_rad"] > 0.05 and py.summary["peak_fin_rate_radps"] <= 0.52 + 1e-9
    assert py.scenario.nominal.m11 == 31.41 and py.refs[0][5] == 1.5  # the vehicle's scenario speed
    assert py.summary["actuator_aware"] is False  # the file's choice (no fin capacity yet)


def write(tmp_path, data, name="v.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def remus_data():
    return yaml.safe_load((VEHICLES_DIR / "remus100.yaml").read_text())


def _set(data, dotted, value):
    node = data
    *parents, leaf = dotted.split(".")
    for p in parents:
        node = node[int(p)] if p.isdigit() else node[p]
    if value is None:
        del node[leaf]
    else:
        node[int(leaf) if leaf.isdigit() else leaf] = value
    return data


@pytest.mark.parametrize("dotted, value, key", [
    ("nominal", None, ":nominal: missing key"),
    ("nominal.m11", -3.0, ":nominal.m11: must be > 0"),
    ("plant.G", "big", ":plant.G: expected a number"),
    ("actuators.fins.0.max_angle", 2.0, ":actuators.fins[0].max_angle: must be in (0, 1] rad"),
    ("plant_actuators.fins.1.area_m2", 0.0, ":plant_actuators.fins[1].area_m2: must be > 0"),
    ("plant_actuators.fins.2.name", "tail", ":plant_actuators.fins: the fins"),
    ("plant_actuators.thruster_time_constant_s", -1, ":plant_actuators.thruster_time_constant_s: expected a time"),
    ("plant_actuators.stall_angle_rad", 3.0, ":plant_actuators.stall_angle_rad: must be <= 1.5"),
    ("controller.gains.rho_q", 0.0, ":controller.gains.rho_q: must be > 0"),
    ("controller.gains.bogus", 1.0, ":controller.gains.bogus: unknown gain"),
    ("controller.actuator_aware", "yes", ":controller.actuator_aware: expected true, false or null"),
    ("guidance.cruise_speed_mps", -1.0, ":guidance.cruise_speed_mps: must be a finite number > 0"),
    ("guidance.speed", 1.0, ":guidance.speed: unknown key"),
    ("limits.max_depth_m", "deep", ":limits.max_depth_m: expected a finite number"),
    ("scenario_speed_mps", 0.0, ":scenario_speed_mps: expected a speed"),
    ("wings", 2, ":wings: unknown key"),
])
def test_an_error_in_a_vehicle_file_names_the_file_and_the_key(tmp_path, dotted, value, key):
    path = write(tmp_path, _set(remus_data(), dotted, value))
    with pytest.raises(ConfigError) as exc:
        load_vehicle(path)
    assert str(exc.value).startswith(f"{path}{key}"), str(exc.value)


def test_not_a_vehicle_file(tmp_path):
    with pytest.raises(ConfigError, match=r"vehicle: unknown name or file 'nosuch' \(shipped: paper, remus100\)"):
        load_vehicle("nosuch")
    path = write(tmp_path, "nominal: [1, 2\n")
    with pytest.raises(ConfigError, match=rf"^{path}: not valid YAML"):
        load_vehicle(path)


def test_vehicle_paper_in_a_daemon_config_keeps_the_shipped_gains():
    """paper.yaml leaves d0, d1 to each tool: `vehicle: paper` flies the daemon's 2.4 m/s / 0.6."""
    shipped = load_config().gains
    assert (shipped.d0, shipped.d1) == (2.4, 0.6)
    assert load_config(overrides={"vehicle": "paper"}).gains == shipped
    assert load_vehicle("paper").gains == ControllerGains()  # the harness's: the paper's figures


def test_the_daemon_config_selects_a_vehicle_and_the_users_keys_win(tmp_path):
    cfg = write(tmp_path, {"vehicle": "remus100", "guidance": {"cruise_speed_mps": 1.2}}, "daemon.yaml")
    c = load_config(cfg)
    assert c.vehicle.m11 == 31.41 and c.actuators.n_fins == 4 and c.actuator_aware is False
    assert c.guidance.cruise_speed_mps == 1.2 and c.guidance.turn_radius_m == 17.5  # the user's, then the file's
    assert c.gains.nav_filter_bw == 4.0  # not in the file: the daemon's default
    assert load_config(overrides={"vehicle": "remus100"}).vehicle.G == 5.86
    assert load_config().vehicle == VehicleParams() and load_config().vehicle_file is None
    bad = write(tmp_path, _set(remus_data(), "nominal.d11", 0.0), "bad.yaml")
    cfg = write(tmp_path, {"vehicle": "bad.yaml"}, "daemon2.yaml")  # relative to the config file
    with pytest.raises(ConfigError, match=rf"^{cfg}: vehicle: {bad}:nominal.d11: must be > 0"):
        load_config(cfg)


def test_a_campaign_file_selects_a_vehicle(tmp_path):
    from autopilot.campaign.fly import run_arguments
    from autopilot.campaign.spec import load_spec

    spec = load_spec(write(tmp_path, {"runs": 2, "vehicle": "remus100", "scenario": "line", "duration_s": 2},
                           "c.yaml"))
    args = run_arguments(spec, 0)
    assert args["scenario"].nominal.m11 == 31.41 and args["layout"].n_fins == 4
    assert args["plant_actuators"].fins and args["thrusters"].time_constant_s == 1.0
    assert args["actuator_aware"] is False
    with pytest.raises(ConfigError, match=r"vehicle: .*bad.yaml:nominal.m11: must be > 0"):
        write(tmp_path, _set(remus_data(), "nominal.m11", -1.0), "bad.yaml")
        load_spec(write(tmp_path, {"runs": 2, "vehicle": "bad.yaml"}, "c2.yaml"))


def test_auv_sim_vehicle_flag(tmp_path):
    cli = [sys.executable, "-m", "autopilot.sim.cli"]
    p = subprocess.run(cli + ["vehicles"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "remus100" in p.stdout and "paper" in p.stdout
    run = cli + ["run", "--scenario", "line", "--duration", "2", "--no-plot", "--no-mcap", "--plant", "python"]
    p = subprocess.run(run + ["--vehicle", "remus100", "--out", str(tmp_path / "r")], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["peak_fin_angle_rad"] > 0.0 and summary["actuator_aware"] is False
    p = subprocess.run(run + ["--vehicle", "nosuch.yaml", "--out", str(tmp_path / "n")], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and "vehicle: unknown name or file 'nosuch.yaml'" in p.stderr
