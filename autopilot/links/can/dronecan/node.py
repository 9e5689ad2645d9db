"""The autopilot as a DroneCAN node, without I/O: the frames it sends and what it makes of what it receives.

:class:`AutopilotNode` numbers the transfers (a 5-bit transfer ID per data type), builds the frames of
RawCommand, ArrayCommand, ArmingStatus, SafetyState and NodeStatus, answers GetNodeInfo, and keeps
:class:`ActuatorFeedback`: the last esc.Status per ESC index, actuator.Status per actuator ID and
NodeStatus per node. It reads no clock: the uptime is counted in control ticks
(:meth:`AutopilotNode.tick`), and the feedback's ages are on the daemon's own time, handed over with
:meth:`AutopilotNode.clock` (the monotonic clock on a vehicle, simulation time in lock step), so a
loaded loop does not stretch a timeout and lock-step simulation stays deterministic.

Priorities are ArduPilot's (libcanard's scale, 0 highest): RawCommand 7, ArrayCommand 8,
ArmingStatus and SafetyState 24, NodeStatus 31; a GetNodeInfo response takes its request's.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

from . import messages as m
from .codec import Reassembler, TransferId, message_id, service_id, transfer_frames
from .profile import DroneCanProfile

PRIORITY_ESC, PRIORITY_SERVO, PRIORITY_SAFETY, PRIORITY_NODE_STATUS = 7, 8, 24, 31
#: a node whose NodeStatus has not come for this long is offline (DSDL OFFLINE_TIMEOUT_MS) [s]
NODE_OFFLINE_S = 3.0
#: a servo whose actuator.Status has not come for this long is shown offline (display only) [s]
SERVO_STALE_S = 1.0

#: types this node takes in: (dtid, is_service) -> signature
RX_SIGNATURES = {(m.ESC_STATUS[0], False): m.ESC_STATUS[1], (m.ACTUATOR_STATUS[0], False): m.ACTUATOR_STATUS[1],
                 (m.NODE_STATUS[0], False): m.NODE_STATUS[1], (m.GET_NODE_INFO[0], True): m.GET_NODE_INFO[1]}


@dataclass
class EscReport:
    """The last esc.Status of one ESC index, when it came (daemon time [s]), its first error count."""

    status: m.EscStatus
    source_node: int
    t_s: float
    first_error_count: int
    count: int = 1


@dataclass
class ActuatorFeedback:
    escs: dict[int, EscReport] = field(default_factory=dict)  #: by esc_index
    actuators: dict[int, tuple[m.ActuatorStatus, float]] = field(default_factory=dict)  #: by id: (status, t_s)
    nodes: dict[int, tuple[m.NodeStatus, float]] = field(default_factory=dict)  #: by node ID: (status, t_s)


class AutopilotNode:
    """See the module docstring. ``rate_hz`` is the control rate (one :meth:`tick` per period)."""

    def __init__(self, profile: DroneCanProfile, rate_hz: float, unique_id: bytes | None = None,
                 software_version: tuple[int, int] = (0, 0)) -> None:
        self.profile = profile
        self.node_id = profile.node_id
        self.period_s = 1.0 / rate_hz
        self.ticks = 0
        self.now_s = 0.0  #: the daemon's time of the latest :meth:`clock` [s]
        self._start_s: float | None = None  #: the first one: an ESC never heard is silent since then
        self.unique_id = unique_id or hashlib.sha256(profile.node_name.encode()).digest()[:16]
        self.software_version = software_version
        self.health, self.mode = m.HEALTH_OK, m.MODE_INITIALIZATION
        self.feedback = ActuatorFeedback()
        self.rx = Reassembler(RX_SIGNATURES)
        self.decode_errors = 0
        self.id_conflicts = 0  #: transfers from another node with this node's ID (a configuration error)
        self._tid: dict[tuple, int] = {}

    # --- time ----------------------------------------------------------------------------------------
    def tick(self) -> None:
        """One control period has passed."""
        self.ticks += 1

    @property
    def uptime_s(self) -> float:
        return self.ticks * self.period_s

    def clock(self, now_s: float) -> None:
        """The daemon's time now [s]: what the feedback received from here on is stamped with."""
        if self._start_s is None:
            self._start_s = now_s
        self.now_s = now_s

    def age_s(self, t_s: float | None) -> float:
        """How long ago ``t_s`` was (None: since the first :meth:`clock`) [s]."""
        start = self._start_s if self._start_s is not None else self.now_s
        return self.now_s - (start if t_s is None else t_s)

    # --- transmit ------------------------------------------------------------------------------------
    def _next_tid(self, key) -> int:
        tid = self._tid.get(key, 0)
        self._tid[key] = (tid + 1) & 31
        return tid

    def _message(self, kind: tuple[int, int], priority: int, payload: bytes) -> list[tuple[int, bytes]]:
        dtid, signature = kind
        return transfer_frames(message_id(priority, dtid, self.node_id), payload, self._next_tid(dtid), signature)

    def raw_command_frames(self, thrusts, enable: bool = True) -> list[tuple[int, bytes]]:
        cmd = self.profile.raw_command(thrusts) if enable else [0] * self.profile.n_esc_slots
        return self._message(m.RAW_COMMAND, PRIORITY_ESC, m.encode_raw_command(cmd))

    def array_command_frames(self, fins, enable: bool = True) -> list[tuple[int, bytes]]:
        fins = fins if enable else [0.0] * len(self.profile.servos)
        return self._message(m.ARRAY_COMMAND, PRIORITY_SERVO, m.encode_array_command(self.profile.array_command(fins)))

    def safety_frames(self, armed: bool, outputs_enabled: bool = True) -> list[tuple[int, bytes]]:
        """ArmingStatus (255 armed / 0) and SafetyState (255 OFF while outputs are enabled, else 0 ON)."""
        arming = m.ARMING_FULLY_ARMED if armed else m.ARMING_DISARMED
        safety = m.SAFETY_OFF if outputs_enabled else m.SAFETY_ON
        return (self._message(m.ARMING_STATUS, PRIORITY_SAFETY, m.encode_u8(arming))
                + self._message(m.SAFETY_STATE, PRIORITY_SAFETY, m.encode_u8(safety)))

    def node_status(self) -> m.NodeStatus:
        return m.NodeStatus(int(self.uptime_s), self.health, self.mode)

    def node_status_frames(self) -> list[tuple[int, bytes]]:
        return self._message(m.NODE_STATUS, PRIORITY_NODE_STATUS, m.encode_node_status(self.node_status()))

    def set_state(self, faults: int, operational: bool, offline: bool = False) -> None:
        """Health from the daemon's fault bits (any: WARNING), mode INITIALIZATION until operational."""
        self.health = m.HEALTH_WARNING if faults else m.HEALTH_OK
        self.mode = m.MODE_OFFLINE if offline else (m.MODE_OPERATIONAL if operational else m.MODE_INITIALIZATION)

    def node_info(self) -> m.NodeInfo:
        return m.NodeInfo(self.node_status(), self.profile.node_name, self.unique_id, self.software_version)

    # --- receive -------------------------------------------------------------------------------------
    def feed(self, can_id: int, data: bytes) -> list[tuple[int, bytes]]:
        """Take one extended frame in; returns the frames to send in answer (a GetNodeInfo response)."""
        done = self.rx.feed(can_id, data, self.uptime_s)
        if done is None:
            return []
        meta, payload = done
        if meta.source == self.node_id:  # our own frames never come back: another node has our ID
            self.id_conflicts += 1
            return []
        try:
            return self._handle(meta, payload, data[-1] & 31)
        except ValueError:  # a payload too short for its type: counted, nothing kept
            self.decode_errors += 1
            self.rx.rejected["decode_error"] += 1
            return []

    def _handle(self, meta: TransferId, payload: bytes, tid: int) -> list[tuple[int, bytes]]:
        fb = self.feedback
        if meta.service:
            if meta.dtid == m.GET_NODE_INFO[0] and meta.request and meta.destination == self.node_id:
                reply = service_id(meta.priority, meta.dtid, False, meta.source, self.node_id)
                return transfer_frames(reply, m.encode_node_info(self.node_info()), tid, m.GET_NODE_INFO[1])
            return []
        if meta.dtid == m.ESC_STATUS[0]:
            s = m.decode_esc_status(payload)
            old = fb.escs.get(s.esc_index)
            first = old.first_error_count if old is not None and s.error_count >= old.first_error_count \
                else s.error_count  # a lower count: the ESC restarted, counting afresh
            fb.escs[s.esc_index] = EscReport(s, meta.source, self.now_s, first, (old.count + 1) if old else 1)
        elif meta.dtid == m.ACTUATOR_STATUS[0]:
            s = m.decode_actuator_status(payload)
            fb.actuators[s.actuator_id] = (s, self.now_s)
        elif meta.dtid == m.NODE_STATUS[0]:
            fb.nodes[meta.source] = (m.decode_node_status(payload), self.now_s)
        return []

    # --- faults --------------------------------------------------------------------------------------
    def actuator_fault(self) -> str | None:
        """The first configured ESC that is silent beyond ``esc_timeout_s``, reports more than
        ``esc_max_errors`` new errors, or whose node reports health ERROR or CRITICAL in its NodeStatus,
        as the operator should read it; None when all are well."""
        p = self.profile
        for esc in p.escs:
            rep = self.feedback.escs.get(esc.esc_index)
            age = self.age_s(rep.t_s if rep is not None else None)
            if age > p.esc_timeout_s:
                heard = "never heard" if rep is None else f"silent {age:.2f} s"
                return f"ESC {esc.esc_index} ({esc.name}) {heard}"
            if rep is not None and rep.status.error_count - rep.first_error_count > p.esc_max_errors:
                return f"ESC {esc.esc_index} ({esc.name}) {rep.status.error_count - rep.first_error_count} errors"
            health = self._node_health(rep.source_node) if rep is not None else None
            if health is not None and health >= m.HEALTH_ERROR:
                word = "ERROR" if health == m.HEALTH_ERROR else "CRITICAL"
                return f"ESC {esc.esc_index} ({esc.name}) node {rep.source_node} health {word}"
        return None

    def _node_health(self, node_id: int) -> int | None:
        """The health a node last reported in NodeStatus, if it did within :data:`NODE_OFFLINE_S`."""
        seen = self.feedback.nodes.get(node_id)
        if seen is None or self.age_s(seen[1]) > NODE_OFFLINE_S:
            return None
        return seen[0].health

    def esc_telemetry(self) -> tuple["EscTelemetry", ...]:
        """What the ground station and the logs show, one entry per configured ESC (layout order)."""
        out = []
        for esc in self.profile.escs:
            rep = self.feedback.escs.get(esc.esc_index)
            if rep is None:
                out.append(EscTelemetry(esc.esc_index, False, 0, math.nan, math.nan, math.nan, 0, 0, False))
                continue
            s = rep.status
            online = self.age_s(rep.t_s) <= self.profile.esc_timeout_s
            fault = s.error_count - rep.first_error_count > self.profile.esc_max_errors
            out.append(EscTelemetry(esc.esc_index, online, s.rpm, s.voltage_v, s.current_a, s.temperature_k,
                                    s.error_count, rep.count, fault))
        return tuple(out)


    def servo_telemetry(self) -> tuple["ServoTelemetry", ...]:
        """The servos' actuator.Status, one entry per configured fin (layout order)."""
        out = []
        for servo in self.profile.servos:
            seen = self.feedback.actuators.get(servo.actuator_id)
            if seen is None:
                out.append(ServoTelemetry(servo.actuator_id, False, math.nan, math.nan, math.nan))
                continue
            s, t_s = seen
            out.append(ServoTelemetry(servo.actuator_id, self.age_s(t_s) <= SERVO_STALE_S, s.position, s.force,
                                      s.speed))
        return tuple(out)

    def actuator_telemetry(self) -> "ActuatorTelemetry":
        return ActuatorTelemetry(self.esc_telemetry(), self.servo_telemetry())


@dataclass(frozen=True)
class ServoTelemetry:
    """One servo as reported: online (heard within SERVO_STALE_S), position [rad], force, speed (NaN: not)."""

    actuator_id: int
    online: bool
    position: float
    force: float
    speed: float


@dataclass(frozen=True)
class ActuatorTelemetry:
    """The DroneCAN feedback of all configured actuators (thruster and fin order)."""

    escs: tuple
    servos: tuple


@dataclass(frozen=True)
class EscTelemetry:
    """One ESC as reported: online (heard within the timeout), rpm, V, A, K (NaN: not reported), errors."""

    esc_index: int
    online: bool
    rpm: int
    voltage_v: float
    current_a: float
    temperature_k: float
    error_count: int
    reports: int  #: esc.Status messages received
    fault: bool = False  #: more new errors than ``esc_max_errors``
