"""Daemon configuration: the shipped default, overrides, and refusals that name the key."""

import subprocess
import sys

import pytest
import yaml

from autopilot.core.params import ConfigError
from autopilot.daemon.config import default_config_text, load_config
from autopilot.daemon.params_table import parameter_table


def test_shipped_default_is_valid_and_commented():
    text = default_config_text()
    assert text.count("#") > 30  # a commented example, not a bare dump
    c = load_config()
    assert c.loop.rate_hz == 100.0 and c.controller_kind == "saturated" and c.vehicle.m11 == 1116.0
    assert c.actuators.n_thrusters == 5 and c.failsafe.nav_lost == "ascend"


def test_user_file_overrides_key_by_key(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"vehicle": {"m11": 1200.0}, "loop": {"rate_hz": 250},
                                    "failsafe": {"gcs_lost": "surface"}}))
    c = load_config(path, {"can.channel": "can1", "mavlink.connect": "udpin:127.0.0.1:15000"})
    assert c.vehicle.m11 == 1200.0 and c.vehicle.m22 == 2133.0
    assert c.loop.rate_hz == 250.0 and c.failsafe.gcs_lost == "surface" and c.failsafe.nav_lost == "ascend"
    assert c.can["channel"] == "can1" and c.mavlink["connect"] == "udpin:127.0.0.1:15000"


@pytest.mark.parametrize("doc, key", [
    ({"vehicle": {"m11": -3}}, "vehicle.m11"),
    ({"loop": {"rate_hz": 5000}}, "loop.rate_hz"),
    ({"loop": {"clock": "sundial"}}, "loop.clock"),
    ({"failsafe": {"nav_lost": "panic"}}, "failsafe.nav_lost"),
    ({"controller": {"gains": {"d1": 1.5}}}, "controller.gains.d1"),
    ({"can": {"bitrate": "fast"}}, "can.bitrate"),
    ({"can": {"wires": 2}}, "can.wires"),
    ({"mavlink": {"connect": "nowhere"}}, "mavlink.connect"),
    ({"limits": {"max_depth_m": float("nan")}}, "limits.max_depth_m"),
    ({"colour": "yellow"}, "colour"),
    ({"actuators": {"thrusters": [{"name": "a"}]}}, "actuators"),
    ({"reference_scenario": "moon"}, "reference_scenario"),
])
def test_invalid_config_refused_with_key(tmp_path, doc, key):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(path)


def test_parameter_defaults_come_from_the_config(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"controller": {"gains": {"c1": 3.0}}, "failsafe": {"nav_timeout_s": 0.2}}))
    table = {p.name: p.default for p in parameter_table(load_config(path))}
    assert table["CTL_C1"] == 3.0 and table["FS_NAV_TMO"] == 0.2 and table["CTL_D0"] == 2.4


def test_daemon_refuses_an_invalid_file_at_start(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("failsafe:\n  overrun: ignore\n")
    p = subprocess.run([sys.executable, "-m", "autopilot", "--config", str(path)], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2
    assert "failsafe.overrun" in p.stderr and "expected one of" in p.stderr


def test_gcs_sysids_is_a_list_of_system_ids(tmp_path):
    import yaml

    from autopilot.daemon.config import load_config as load

    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"mavlink": {"connect": "udpin:127.0.0.1:14550", "gcs_sysids": [255, 250]}}))
    assert load(str(path)).mavlink["gcs_sysids"] == (255, 250)
    assert load().mavlink["gcs_sysids"] == ()  # the default: any system may be a ground station
    for bad in (255, [0], ["x"], [256]):
        path.write_text(yaml.safe_dump({"mavlink": {"connect": "udpin:127.0.0.1:14550", "gcs_sysids": bad}}))
        with pytest.raises(ConfigError, match="mavlink.gcs_sysids"):
            load(str(path))
