"""The vehicle's state files: crash-safe writes, and loads that never drop a damaged file silently.

Generic API (any small JSON state, e.g. a persisted signing timestamp):

* :func:`atomic_write` / :func:`write_json`: a temp file in the same directory, flush + fsync,
  rename over the target, fsync the directory; a crash leaves the old or the new file, whole.
* :func:`read_json`: the decoded file, or None when it does not exist. A file that exists but cannot
  be read as JSON (truncated, bit rot, not UTF-8) is renamed aside to
  ``NAME.corrupt-<UTC stamp>`` and :class:`CorruptStateFile` is raised naming both paths and the
  reason; the caller starts from an empty / default value and shows the reason (log, STATUSTEXT).
* :func:`quarantine`: the same renaming for a file whose JSON is well formed but whose content the
  caller refuses.
* :func:`remove_stale_temps`: temp files a crash left behind (never a state: the rename did not
  happen).

Mission lists (``mission.json``, ``fence.json``, ``rally.json``, :data:`STORE_FILES`):
:func:`load_mission_list` and :func:`save_mission_list`. The mission's progress (current item, DO_JUMP
counters: ``progress.json``): :func:`load_progress`, :func:`save_progress`, :func:`remove_progress`.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

STORE_FILES = {0: "mission.json", 1: "fence.json", 2: "rally.json"}


class CorruptStateFile(Exception):
    """A state file that exists but could not be used; it was moved to ``moved_to`` (None if even
    the rename failed)."""

    def __init__(self, path: Path, reason: str, moved_to: Path | None):
        self.path = Path(path)
        self.reason = reason
        self.moved_to = moved_to
        where = f"kept as {moved_to.name}" if moved_to is not None else "could not be moved aside"
        super().__init__(f"{self.path}: corrupt ({reason}); {where}")

    def short(self) -> str:
        """At most 50 characters, for a STATUSTEXT: which file, that it is damaged."""
        return f"CORRUPT {self.path.name}: started empty"[:50]


def atomic_write(path: Path | str, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a crash leaves either the old or the new file, whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=str(path.parent))
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o644)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(path.parent)


def _fsync_dir(directory: Path) -> None:
    # The rename is durable only once the directory entry is on disk.
    try:
        dfd = os.open(str(directory), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def write_json(path: Path | str, obj: Any, **dumps_kwargs) -> None:
    """:func:`atomic_write` of ``json.dumps(obj, **dumps_kwargs)`` (UTF-8)."""
    atomic_write(path, json.dumps(obj, **dumps_kwargs).encode("utf-8"))


def quarantine(path: Path | str, reason: str) -> CorruptStateFile:
    """Rename ``path`` aside as ``NAME.corrupt-<UTC stamp>`` and return the error that describes it."""
    path = Path(path)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())  # a file name, not control
    target = path.with_name(f"{path.name}.corrupt-{stamp}")
    n = 1
    while target.exists():  # two damaged loads in one second keep both copies
        target = path.with_name(f"{path.name}.corrupt-{stamp}-{n}")
        n += 1
    try:
        os.replace(path, target)
        _fsync_dir(path.parent)
    except OSError:
        target = None
    return CorruptStateFile(path, reason, target)


def read_json(path: Path | str) -> Any:
    """The decoded JSON of ``path``; None when the file does not exist.

    Raises :class:`CorruptStateFile` (after moving the file aside) when it exists but is not valid
    UTF-8 JSON. An unreadable file (permissions) raises OSError: that is not damage, so it stays.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        reason = "empty file" if not raw.strip() else f"{type(e).__name__}: {e}"
        raise quarantine(path, reason) from None


def load_checked(path: Path | str, parse: Callable[[Any], Any]) -> Any:
    """``parse(read_json(path))``, or None when the file does not exist; a file that is not JSON or
    that ``parse`` refuses (ValueError, KeyError, TypeError) is moved aside: CorruptStateFile."""
    obj = read_json(path)
    if obj is None:
        return None
    try:
        return parse(obj)
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise quarantine(path, f"{type(e).__name__}: {e}") from None


def remove_stale_temps(state_dir: Path | str, names) -> None:
    """Delete the temp files of writes a crash cut short (the target is untouched by them)."""
    for name in names:
        for stale in Path(state_dir).glob(f".{name}.*.tmp"):
            try:
                stale.unlink()
            except OSError:
                pass


# -- mission lists ---------------------------------------------------------------------------------
def mission_path(state_dir: Path | str, mission_type: int) -> Path:
    return Path(state_dir) / STORE_FILES[mission_type]


def load_mission_list(state_dir: Path | str, mission_type: int):
    """The stored list of ``mission_type`` (an empty one when there is none).

    Raises :class:`CorruptStateFile` when the file is damaged (moved aside; start empty)."""
    from mission import model as mm

    def parse(obj):
        m = mm.Mission.from_json(obj)
        if m.mission_type != mission_type:
            raise ValueError(f"holds mission type {m.mission_type}, expected {mission_type}")
        return m

    m = load_checked(mission_path(state_dir, mission_type), parse)
    return m if m is not None else mm.Mission((), mission_type)


def save_mission_list(state_dir: Path | str, mission) -> None:
    """Persist a whole list, atomically."""
    write_json(mission_path(state_dir, mission.mission_type), mission.to_json(), allow_nan=True)


# -- mission progress ------------------------------------------------------------------------------
PROGRESS_FILE = "progress.json"


def progress_path(state_dir: Path | str) -> Path:
    return Path(state_dir) / PROGRESS_FILE


def load_progress(state_dir: Path | str):
    """The persisted :class:`mission.executor.Progress` (current item, jump counters), or None.

    Temp files of a write a crash cut short are removed first. Raises :class:`CorruptStateFile` when
    the file is damaged (moved aside; the progress starts over)."""
    from mission.executor import Progress

    remove_stale_temps(state_dir, [PROGRESS_FILE])
    return load_checked(progress_path(state_dir), Progress.from_json)


def save_progress(state_dir: Path | str, progress) -> None:
    """Persist the mission progress, atomically (a crash keeps the previous item, never half a file)."""
    write_json(progress_path(state_dir), progress.to_json())


def remove_progress(state_dir: Path | str) -> None:
    """Forget the progress (a new mission, a clear)."""
    try:
        progress_path(state_dir).unlink()
    except FileNotFoundError:
        pass
