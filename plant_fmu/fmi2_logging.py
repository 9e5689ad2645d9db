"""FMI 2 logger callbacks that stay valid for the life of the process.

fmpy formats the variadic FMI 2 logger message with a native proxy (``fmpy.logging.addLoggerProxy``)
that keeps *one* global pointer to the Python logger it forwards to, shared by every FMU in the
process, fmpy's own default callbacks included. A per-instance ``ctypes`` logger that is later
garbage-collected leaves that pointer dangling, and the next FMI 2 log message anywhere in the
process (a refused instantiate, say) jumps to freed memory. So there is exactly one logger thunk,
created here and never freed; it dispatches on the ``componentEnvironment`` token to the handler
registered for that instance.
"""

from __future__ import annotations

import ctypes
import itertools
import threading
from typing import Callable

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

Handler = Callable[[int, str, str], None]  # (status, category, message)

_handlers: dict[int, Handler] = {}
_lock = threading.Lock()
_tokens = itertools.count(1)


def _text(b) -> str:
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b or "")


def _dispatch(env, instance_name, status, category, message):  # noqa: ANN001 - ctypes callback
    handler = _handlers.get(env or 0)
    if handler is not None:
        handler(int(status), _text(category), _text(message))


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)  # immortal: see the module docstring
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def callbacks(handler: Handler) -> tuple[fmi2CallbackFunctions, int]:
    """FMI 2 callbacks whose log messages go to ``handler``; returns (callbacks, token)."""
    token = next(_tokens)
    with _lock:
        _handlers[token] = handler
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = ctypes.c_void_p(token)
    try:  # the proxy formats the variadic message; without it the raw format string arrives
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # noqa: BLE001 # pragma: no cover
        pass
    return cb, token


def release(token: int) -> None:
    """Forget the handler of a freed instance (the callbacks struct itself may be dropped)."""
    with _lock:
        _handlers.pop(token, None)
