"""python-can bus construction from a configuration mapping.

A bus configuration is a plain mapping (from the daemon's YAML, a test, the simulator)::

    {"interface": "socketcan", "channel": "vcan0"}                      # vehicle / UML guest
    {"interface": "socketcand", "channel": "vcan0",
     "host": "127.0.0.1", "port": 29536}                                  # loopback hub
    {"interface": "pcan", "channel": "PCAN_USBBUS1", "bitrate": 500000}   # any python-can backend

Keys: ``interface`` and ``channel`` (required), ``bitrate`` (int, for backends that set it;
SocketCAN takes it from ``ip link``), ``fd`` (bool, default false; the protocol uses classic
frames either way), ``host``/``port`` (socketcand), ``receive_buffer_bytes`` (SocketCAN
``SO_RCVBUFFORCE`` size, default 4 MiB, so bursts are not dropped by the kernel), ``options``
(a mapping passed unchanged to :class:`can.Bus`). Unknown keys are refused, naming the key.

``interface: socketcand`` opens :class:`~autopilot.links.can.socketcand.SocketcandBus`, this
package's client of the socketcand protocol (a python-can bus with a batch path; python-can's
own client is slower per frame group). Any python-can bus, python-can's socketcand client
included, can still be handed to the links directly (``CanVehicleLink.from_bus(bus)``).
"""

from __future__ import annotations

import logging
import socket
from typing import Any, Mapping

import can

from autopilot.core.params import ConfigError

DEFAULT_RCVBUF = 4 * 1024 * 1024

# python-can's socketcand client warns "Got incomplete message" whenever a TCP read ends inside a
# frame, which is ordinary stream segmentation under load, not a fault; keep its real errors.
logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
_KEYS = ("interface", "channel", "bitrate", "fd", "host", "port", "receive_buffer_bytes", "options")


def validate_bus_config(config: Mapping[str, Any], where: str = "can") -> dict[str, Any]:
    """Check a bus configuration and return a normalised copy. Raises ConfigError naming the key."""
    if not isinstance(config, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(config).__name__}")
    for key in config:
        if key not in _KEYS:
            raise ConfigError(f"{where}.{key}: unknown key (expected one of {', '.join(_KEYS)})")
    out: dict[str, Any] = {}
    for key in ("interface", "channel"):
        v = config.get(key)
        if not isinstance(v, str) or not v:
            raise ConfigError(f"{where}.{key}: required, a non-empty string")
        out[key] = v
    if "bitrate" in config:
        v = config["bitrate"]
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise ConfigError(f"{where}.bitrate: expected a positive integer, got {v!r}")
        out["bitrate"] = v
    v = config.get("fd", False)
    if not isinstance(v, bool):
        raise ConfigError(f"{where}.fd: expected true or false, got {v!r}")
    out["fd"] = v
    if "host" in config:
        if not isinstance(config["host"], str):
            raise ConfigError(f"{where}.host: expected a string")
        out["host"] = config["host"]
    if "port" in config:
        v = config["port"]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 < v < 65536:
            raise ConfigError(f"{where}.port: expected a TCP port 1-65535, got {v!r}")
        out["port"] = v
    if out["interface"] == "socketcand":
        for key in ("host", "port"):
            if key not in out:
                raise ConfigError(f"{where}.{key}: required for interface socketcand")
    v = config.get("receive_buffer_bytes", DEFAULT_RCVBUF)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ConfigError(f"{where}.receive_buffer_bytes: expected an integer >= 0, got {v!r}")
    out["receive_buffer_bytes"] = v
    opts = config.get("options", {})
    if not isinstance(opts, Mapping):
        raise ConfigError(f"{where}.options: expected a mapping")
    out["options"] = dict(opts)
    return out


def open_bus(config: Mapping[str, Any], can_filters: list[dict] | None = None) -> can.BusABC:
    """Open a python-can bus for ``config`` (see module docstring) with optional filters."""
    cfg = validate_bus_config(config)
    kwargs: dict[str, Any] = dict(interface=cfg["interface"], channel=cfg["channel"])
    if "bitrate" in cfg:
        kwargs["bitrate"] = cfg["bitrate"]
    if cfg["fd"]:
        kwargs["fd"] = True
    if can_filters is not None:
        kwargs["can_filters"] = can_filters
    kwargs.update(cfg["options"])
    if cfg["interface"] == "socketcand":
        # our socketcand client: the same protocol as python-can's, with a batch path for frame
        # groups (see autopilot.links.can.socketcand for why)
        from .socketcand import SocketcandBus

        del kwargs["interface"]
        return SocketcandBus(host=cfg["host"], port=cfg["port"], **kwargs)
    bus = can.Bus(**kwargs)
    if cfg["interface"] == "socketcan" and cfg["receive_buffer_bytes"]:
        set_receive_buffer(bus, cfg["receive_buffer_bytes"])
    return bus


def set_receive_buffer(bus: can.BusABC, nbytes: int) -> int:
    """Enlarge a SocketCAN bus's kernel receive buffer (SO_RCVBUFFORCE, else SO_RCVBUF).

    Returns the size the kernel reports afterwards (0 if the bus has no socket)."""
    sock = getattr(bus, "socket", None)
    if sock is None:
        return 0
    try:
        sock.setsockopt(socket.SOL_SOCKET, getattr(socket, "SO_RCVBUFFORCE", 33), nbytes)
    except OSError:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, nbytes)
    return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)


def socketcan_available(channel: str = "vcan0") -> bool:
    """True where a kernel SocketCAN ``channel`` exists and can be bound (vcan tests, benchmarks)."""
    import os

    if not os.path.exists(f"/sys/class/net/{channel}") or not hasattr(socket, "AF_CAN"):
        return False
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        try:
            s.bind((channel,))
        finally:
            s.close()
        return True
    except OSError:
        return False
