"""Keep numba's on-disk cache of the compiled law consistent with its sources.

numba (``cache=True``) checks only a function's own file when it loads cached machine code, but
the law's functions are compiled together across files (``autopilot/core/law/*.py`` and the batch
loop that inlines them, ``autopilot/sim/batch/closed_loop.py``): after an edit of one file, the
cached code of the others would still hold the old version. So the package fingerprints these
sources at import, and when the fingerprint differs from the one the cache was built with, it
drops the cache's index files (numba then compiles afresh). An installed package does not change,
so this costs one hash of a few files per process; a read-only install is left alone.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_ROOT = Path(__file__).resolve().parent
#: the source folders whose functions numba compiles together
COMPILED_DIRS = (_ROOT / "core" / "law", _ROOT / "sim" / "batch")
FINGERPRINT_FILE = "compiled-law.fingerprint"


def fingerprint() -> str:
    h = hashlib.sha256()
    for folder in COMPILED_DIRS:
        for path in sorted(folder.glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def cache_dirs() -> list[Path]:
    """Where numba keeps the cache of these folders: ``NUMBA_CACHE_DIR`` (mirroring the source
    path) if set, else each folder's ``__pycache__``."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        return [Path(root) / str(f).lstrip(os.sep) for f in COMPILED_DIRS] + [Path(root)]
    return [f / "__pycache__" for f in COMPILED_DIRS]


def invalidate_if_stale() -> bool:
    """Drop the cached index files if the sources changed since they were built; True if it did.
    With no cache yet, the stamp is written now: the cache this process builds is of these sources."""
    try:
        current = fingerprint()
        dirs = cache_dirs()
        stamp = dirs[0] / FINGERPRINT_FILE
        if stamp.exists() and stamp.read_text() == current:
            return False
        indexes = [p for d in dirs if d.is_dir() for p in d.rglob("*.nbi")]
        for index in indexes:
            index.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(current)
        return bool(indexes)
    except OSError:  # a read-only install: its sources and cache do not change
        return False
