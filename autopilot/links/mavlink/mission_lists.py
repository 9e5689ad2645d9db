"""The accepted mission lists (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`): the
mission, fence and rally lists as the vehicle holds them, what the daemon reads of them and reports
into them, their persistence (:mod:`autopilot.links.mavlink.storage`), and the mission's progress.
The transfers that change them are :mod:`.mission_protocol`.

Progress and resume: the daemon hands each tick's :class:`mission.executor.Progress` (current item,
DO_JUMP counters, active/complete) to :meth:`MissionLists.set_progress`; it is persisted with the
mission (``progress.json``, atomic) on the timer thread. After a restart MISSION_CURRENT reports the
persisted item as PAUSED, and a resume (MISSION_START with param1 = -1, ``auv-mission start
--resume``, or a switch to the MISSION mode) flies on from it with the persisted counters. A start
at an explicit item (MISSION_START param1 >= 0) starts the counters afresh; DO_SET_MISSION_CURRENT
and MISSION_SET_CURRENT move the current item (the running mission flies on from it) and keep the
counters, unless DO_SET_MISSION_CURRENT's param2 (reset) is 1. A new mission or a clear starts the
progress over.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from autopilot.links.mavlink import storage
from autopilot.links.mavlink.peers import REACHED_BURST, REACHED_RATE_PER_S
from mission import executor as mex
from mission import model as mm
from mission.mavlink2 import mavlink


@dataclass(frozen=True)
class ActiveMission:
    """The accepted mission. ``version`` changes only when a new mission is accepted or the mission is
    cleared (start over); ``revision`` also changes when the waypoints are recomputed for new parameter
    values (GUI_CRUISE_SPD, GUI_ACC_RAD) of the same mission (keep the progress, refresh the list)."""

    version: int
    revision: int
    mission: mm.Mission
    waypoints: tuple[mm.Waypoint, ...]
    plan: Any = None  #: mission.executor.MissionPlan of the mission (and the rally points)



class MissionLists:
    """Mission, fence and rally as accepted: the daemon's view, the progress, the persistence."""

    # ---------------------------------------------------------------------- daemon-facing API
    def active_mission(self) -> ActiveMission:
        return self._active

    @property
    def mission_version(self) -> int:
        return self._active.version

    def waypoints(self) -> tuple[mm.Waypoint, ...]:
        return self._active.waypoints

    def fence(self) -> mm.Mission:
        return self._lists[1]

    def rally(self) -> mm.Mission:
        return self._lists[2]

    @property
    def current_seq(self) -> int:
        return self._current_seq

    def current_request(self) -> tuple[int, int]:
        """(counter, seq): the counter changes each time the GCS sets the current item."""
        return self._current_request, self._current_seq

    # The three calls below are made from the daemon's tick: they only queue the message (a deque
    # append, never a lock or a socket); the timer thread sends it within 10 ms.
    def set_current(self, seq: int) -> None:
        """Daemon: the vehicle now flies item ``seq``. MISSION_CURRENT goes out when it changes."""
        seq = int(seq)
        if seq == self._current_seq and self._current_announced:
            return
        self._current_seq = seq
        self._current_announced = True
        self._outbox.append(self._send_mission_current)

    def mission_plan(self):
        """The active mission's executor plan, with where a start or resume begins (the daemon's tick
        reads it: an attribute read of an immutable object)."""
        return self._plan_view

    def set_progress(self, progress: "mex.Progress") -> None:
        """Daemon: the executor's progress changed. Persisted (atomic) on the timer thread."""
        self._progress = progress
        self._outbox.append(lambda: self._persist_progress(progress))

    def resume_point(self) -> tuple[int, tuple[tuple[int, int], ...]]:
        """(item, jump counters) a resume flies on from: the persisted progress of this mission while
        it is not complete, else the current item (the first after a completed mission), no jumps made."""
        p = self._progress
        if p is not None and p.fingerprint == self._active.plan.fingerprint and p.state == "active":
            return p.seq, p.jumps
        return (0 if p is not None and p.state == "complete" else self._current_seq), ()

    def _set_start(self, seq: int, jumps: tuple[tuple[int, int], ...]) -> None:
        """Where the next start flies from (set before the vehicle is asked to start: its tick sees both)."""
        self._start = (int(seq), tuple(jumps))
        self._plan_view = replace(self._active.plan, start_seq=self._start[0], start_jumps=self._start[1])

    def _note_progress(self, seq: int, jumps: tuple[tuple[int, int], ...]) -> None:
        """The ground set the current item or started the mission: that is the progress until the
        vehicle reports its own (persisted on the timer thread)."""
        prog = mex.Progress(self._active.plan.fingerprint, int(seq), tuple(jumps), "active")
        self._progress = prog
        self._outbox.append(lambda: self._persist_progress(prog))

    def _persist_progress(self, progress: "mex.Progress") -> None:
        if self.state_dir is None:
            return
        try:
            storage.save_progress(self.state_dir, progress)
        except OSError as e:
            self._status(f"progress not stored: {e.strerror}"[:50], mavlink.MAV_SEVERITY_ERROR)

    def _load_progress(self) -> "mex.Progress | None":
        if self.state_dir is None:
            return None
        try:
            return storage.load_progress(self.state_dir)
        except storage.CorruptStateFile as e:
            self.state_problems.append(e)
            self.warnings.append(f"{e}; mission progress starts over")
        except OSError as e:
            self.warnings.append(f"{storage.progress_path(self.state_dir)}: unreadable ({e})")
        return None

    def item_reached(self, seq: int) -> None:
        """Daemon: item ``seq`` reached. Sends MISSION_ITEM_REACHED, at most REACHED_RATE_PER_S (a
        DO_JUMP loop over a point already reached passes it every other tick)."""
        self._reached = int(seq)
        if self._allowed(self._status_buckets, "reached", REACHED_RATE_PER_S, REACHED_BURST):
            self._outbox.append(lambda: self._send(lambda m: m.mission_item_reached_send(int(seq))))

    def limits(self) -> mm.MissionLimits:
        p = self.params
        return mm.MissionLimits(depth_max_m=p.get("LIM_DEPTH_MAX"), max_items=self.config.max_items,
                                speed_max_mps=p.get("GUI_SPD_MAX"), range_max_m=p.get("LIM_RANGE_MAX"),
                                acceptance_max_m=self.config.acceptance_max_m, origin=self.config.origin,
                                default_acceptance_m=p.get("GUI_ACC_RAD"),
                                min_loiter_radius_m=_min_loiter_radius_m(p.get("GUI_R_MAX")))

    def _make_active(self, mission: mm.Mission) -> ActiveMission:
        wps = mm.to_waypoints(mission, self.config.origin, self.params.get("GUI_CRUISE_SPD"),
                              self.params.get("GUI_ACC_RAD"))
        plan = mex.compile_plan(mission, self.limits(), self.params.get("GUI_CRUISE_SPD"), self._lists[2])
        self._revision += 1
        if not hasattr(self, "_progress"):  # the first call (server start): the persisted progress
            self._progress = self._load_progress()
        start = getattr(self, "_start", (0, ()))
        self._plan_view = replace(plan, start_seq=start[0], start_jumps=start[1])
        return ActiveMission(self._version, self._revision, mission, wps, plan)

    def _refresh_active(self) -> None:
        self._active = self._make_active(self._lists[0])

    def _on_param_change(self, name: str, value: float) -> None:
        if name in ("GUI_CRUISE_SPD", "GUI_ACC_RAD", "GUI_R_MAX"):
            with self._lock:
                self._refresh_active()

    # persistence
    def _load_list(self, mission_type: int) -> mm.Mission:
        if self.state_dir is None:
            return mm.Mission((), mission_type)
        try:
            return storage.load_mission_list(self.state_dir, mission_type)
        except storage.CorruptStateFile as e:
            self.state_problems.append(e)
            self.warnings.append(f"{e}; starting with an empty {mm.MISSION_TYPE_NAMES[mission_type]}")
            return mm.Mission((), mission_type)
        except OSError as e:
            self.warnings.append(f"{storage.mission_path(self.state_dir, mission_type)}: unreadable ({e}); "
                                 "starting with an empty list")
            return mm.Mission((), mission_type)

    def _commit(self, mission: mm.Mission) -> None:
        """Persist then publish a whole, validated list (caller holds the lock)."""
        if self.state_dir is not None:
            storage.save_mission_list(self.state_dir, mission)
        self._lists[mission.mission_type] = mission
        if mission.mission_type == 0:
            self._version += 1
            self._active = self._make_active(mission)
            self._current_seq = 0
            self._reached = None
            self._set_start(0, ())
            self._progress = None  # a new list starts over: its progress is persisted from its first tick
            if self.state_dir is not None:
                storage.remove_progress(self.state_dir)
        elif mission.mission_type == mm.MISSION_TYPE_RALLY:
            self._refresh_active()  # RTL goes to the nearest rally point


def _min_loiter_radius_m(r_max_radps: float) -> float:
    """The tightest circle [m] the daemon's guidance loiters on, at its lowest speed, for the default
    vehicle (the server is not given the vehicle model; the pilot's guidance checks its own again)."""
    from autopilot.core.guidance import GuidanceSettings
    from autopilot.core.loiter import min_loiter_radius_m
    from autopilot.core.params import VehicleParams

    return min_loiter_radius_m(VehicleParams(), GuidanceSettings().min_speed_mps, r_max_radps)
