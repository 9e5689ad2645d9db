"""The parameter protocol (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`) over
:class:`autopilot.parameters.ParameterStore`: list, read, set (refusals keep the old value).
"""

from __future__ import annotations

from autopilot.links.mavlink.peers import DEFAULT, GROUND
from autopilot.parameters import ParamError
from mission.mavlink2 import mavlink


class ParameterProtocol:
    """PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET."""

    # -- parameters ----------------------------------------------------------------------------
    def _send_param(self, name: str, to=DEFAULT) -> None:
        v = self.params.get(name)
        idx = self.params.index(name)
        n = len(self.params)
        self._send(lambda m: m.param_value_send(name.encode(), v, mavlink.MAV_PARAM_TYPE_REAL32, n, idx), to)

    def _on_param_request_list(self, msg, src) -> None:
        for name in list(self.params):
            self._send_param(name)

    def _on_param_request_read(self, msg, src) -> None:
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            defs = self.params.definitions()
            if msg.param_index >= len(defs):
                return
            name = defs[msg.param_index].name
        if name in self.params:
            self._send_param(name)

    def _on_param_set(self, msg, src) -> None:
        name = _param_name(msg.param_id)
        if name not in self.params:
            self._status(f"no parameter {name}"[:50], mavlink.MAV_SEVERITY_WARNING)
            return
        try:
            self.params.set(name, float(msg.param_value))
        except ParamError as e:
            self._status(str(e)[:50], mavlink.MAV_SEVERITY_WARNING)
        except OSError as e:
            self._status(f"{name} not stored: {e.strerror}"[:50], mavlink.MAV_SEVERITY_ERROR)
        else:
            return self._send_param(name, GROUND)  # a new value: every ground station updates its cache
        self._send_param(name)  # refused: the value in force, to the requester only

    #: message type -> handler, merged into MavlinkServer._handlers
    PARAMETER_HANDLERS = {
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
    }


def _param_name(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.split("\x00", 1)[0].strip()
