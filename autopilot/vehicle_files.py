"""Vehicle files: YAML on disk to the core's plain values, and back.

The core (``autopilot/core``) does no I/O: it builds :class:`VehicleParams` and
:class:`ActuatorLayout` from plain mappings (``from_dict``). This module, at the edge, reads the
files and hands the mappings in, so a file error and a value error both name the file and the key
(``v.yaml:actuators.thrusters[0].max_thrust: ...``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import yaml

from autopilot.core.allocation import ActuatorLayout
from autopilot.core.params import ConfigError, VehicleParams


def read_yaml_section(path: str | Path, key: str | None = None) -> tuple[Any, str]:
    """A YAML file's content, or its sub-mapping ``key``, and the ``where`` prefix for error messages."""
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    if key is None:
        return data, str(path)
    if not isinstance(data, Mapping) or key not in data:
        raise ConfigError(f"{path}: missing key {key!r}")
    return data[key], f"{path}:{key}"


def load_params_yaml(path: str | Path, key: str | None = None) -> VehicleParams:
    """Vehicle parameters [SI] from a YAML file, optionally from its sub-mapping ``key``."""
    data, where = read_yaml_section(path, key)
    return VehicleParams.from_dict(data, where=where)


def save_params_yaml(params: VehicleParams, path: str | Path) -> None:
    """Write ``params`` as a flat YAML mapping, in the order of the fields (what a reader expects)."""
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(params.to_dict(), fh, sort_keys=False)


def load_layout_yaml(path: str | Path, key: str | None = "actuators") -> ActuatorLayout:
    """An actuator layout from a YAML file (from its sub-mapping ``key`` if given)."""
    data, where = read_yaml_section(path, key)
    return ActuatorLayout.from_dict(data, where=where)
