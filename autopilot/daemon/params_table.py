"""The MAVLink parameter table with its defaults taken from the daemon configuration.

A fresh state directory starts from the config file's values; a value set over MAVLink persists in
the state directory and wins over the file from then on (the usual autopilot rule: parameters live
on the vehicle). A config value outside a parameter's range is a configuration error.
"""

from __future__ import annotations

from dataclasses import replace

from autopilot.core.params import ConfigError
from autopilot.parameters import PARAMETERS, ParamError

from .config import DaemonConfig
from .pilot import FENCE_ACTIONS, GCS_ACTIONS, SP_ACTIONS



def config_parameter_values(c: DaemonConfig) -> dict[str, tuple[str, float]]:
    """Parameter name -> (config key, value) for every parameter the config sets."""
    g, gd = c.guidance, c.gains
    out = {
        "CTL_D0": ("controller.gains.d0", gd.d0), "CTL_D1": ("controller.gains.d1", gd.d1),
        "CTL_D2": ("controller.gains.d2", gd.d2), "CTL_C1": ("controller.gains.c1", gd.c1),
        "CTL_C2": ("controller.gains.c2", gd.c2), "CTL_RHO_U": ("controller.gains.rho_u", gd.rho_u),
        "CTL_RHO_Q": ("controller.gains.rho_q", gd.rho_q), "CTL_RHO_R": ("controller.gains.rho_r", gd.rho_r),
        "CTL_GAMMA_A": ("controller.gains.gamma_a", gd.gamma_a),
        "CTL_RATE_HZ": ("loop.rate_hz", c.loop.rate_hz),
        "GUI_CRUISE_SPD": ("guidance.cruise_speed_mps", g.cruise_speed_mps),
        "GUI_LOOKAHEAD": ("guidance.lookahead_m", g.lookahead_m),
        "GUI_ACC_RAD": ("guidance.acceptance_radius_m", c.acceptance_radius_m),
        "GUI_R_MAX": ("guidance.r_max_radps", g.r_max_radps),
        "GUI_THETA_MAX": ("guidance.theta_max_rad", g.theta_max_rad),
        "GUI_APPR_DIST": ("guidance.approach_distance_m", g.approach_distance_m),
        "LIM_DEPTH_MAX": ("limits.max_depth_m", c.limits.max_depth_m),
        "LIM_PITCH_MAX": ("limits.max_pitch_rad", c.limits.max_pitch_rad),
        "FS_NAV_TMO": ("failsafe.nav_timeout_s", c.failsafe.nav_timeout_s),
        "FS_GCS_TMO": ("failsafe.gcs_timeout_s", c.failsafe.gcs_timeout_s),
        "FS_SP_TMO": ("failsafe.setpoint_timeout_s", c.failsafe.setpoint_timeout_s),
    }
    if c.failsafe.setpoint_lost in SP_ACTIONS:
        out["FS_SP_ACTION"] = ("failsafe.setpoint_lost", SP_ACTIONS[c.failsafe.setpoint_lost])
    if c.failsafe.gcs_lost in GCS_ACTIONS:
        out["FS_GCS_ACTION"] = ("failsafe.gcs_lost", GCS_ACTIONS[c.failsafe.gcs_lost])
    # every configurable fence action has a code: the parameter always holds it
    out["FS_FENCE_ACT"] = ("failsafe.fence_action", FENCE_ACTIONS[c.failsafe.fence_action])
    return out


def parameter_table(c: DaemonConfig):
    values = config_parameter_values(c)
    table = []
    for p in PARAMETERS:
        if p.name in values:
            key, value = values[p.name]
            try:
                value = p.check(value)
            except ParamError as exc:
                raise ConfigError(f"{key}: {exc}") from None
            p = replace(p, default=value)
        table.append(p)
    return tuple(table)
