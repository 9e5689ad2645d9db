"""Who gets what on a udpin link (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`).

Telemetry goes to the addresses that sent a GCS HEARTBEAT within PEER_TIMEOUT_S; what is sent while
handling a request (the receive thread) goes to the requester only, rate limited per address.
pymavlink's udpin keeps no per-packet sender, so ``_udp_recv`` / ``_udp_write`` replace its
``recv`` / ``write`` and remember the source address of each datagram.
"""

from __future__ import annotations

import threading
import time

from mission.mavlink2 import mavlink


PEER_TIMEOUT_S = 15.0  # udpin: a ground station silent this long no longer gets our telemetry

# Replies to one peer (udpin: one source address) are rate limited with token buckets (tokens per
# second, burst): every reply, generous enough for a 1000-item mission at link speed; and the
# STATUSTEXTs that explain a refusal, so that a stream of bad requests cannot turn into a flood.
REPLY_RATE_PER_S, REPLY_BURST = 3000.0, 5000.0
STATUS_RATE_PER_S, STATUS_BURST = 2.0, 5.0
# MISSION_ITEM_REACHED to the ground stations (the rest are dropped; MISSION_CURRENT carries on).
REACHED_RATE_PER_S, REACHED_BURST = 10.0, 10.0
# The daemon's informational STATUSTEXTs (its events: modes, items, jumps); warnings and worse always go.
DAEMON_TEXT_RATE_PER_S, DAEMON_TEXT_BURST = 20.0, 50.0


class _Bucket:
    """A token bucket: ``take()`` is True while the average rate stays under ``rate`` per second."""

    __slots__ = ("rate", "burst", "tokens", "stamp")

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst, self.tokens, self.stamp = rate, burst, burst, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


#: told to each ground station that connects while signing is off (access.py: why)
SIGNING_OFF_WARNING = "signing off: any station on the link can command"

# Destinations of a message (see MavlinkServer._send): DEFAULT is the requester when sent while handling
# a request (the receive thread), the ground stations otherwise; GROUND is every ground station, plus the
# requester when there is one.
DEFAULT, GROUND = "default", "ground"


class PeerRouting:
    """Addressing of udpin datagrams, ground-station identification, per-peer rate limits."""

    def _udp_recv(self, n=None) -> bytes:
        """udpin: one datagram, remembering its source address (pymavlink's keeps no per-packet
        sender). Packets still buffered from the previous datagram are parsed first, so that each
        message is credited to the address it came from; what is left of it once the parser makes
        no more progress is a truncated frame and is dropped: a MAVLink frame never spans two
        datagrams, and pymavlink's stream parser would otherwise swallow the next datagram, from
        any peer, into it (a truncated header claiming 255 bytes blinded the server to the next
        ten heartbeats of a ground station)."""
        conn = self.conn
        left = conn.mav.buf_len()
        if left > 0 and left != self._buffered_first:
            self._buffered_first = left   # the parser gets another pass; no progress next time = truncated
            return b""
        if left > 0:
            self._drop_truncated_frame()
        self._buffered_first = 0
        try:
            data, address = conn.port.recvfrom(65535)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            return b""
        self._rx_address = address
        self.stats["datagrams"] = self.stats.get("datagrams", 0) + 1
        return data

    def _drop_truncated_frame(self) -> None:
        mav = self.conn.mav
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length = 8   # pymavlink's initial HEADER_LEN_V1 + 2: look for a new frame
        self.stats["truncated"] = self.stats.get("truncated", 0) + 1

    def _udp_write(self, buf: bytes) -> None:
        """udpin: send to the destinations :meth:`_send` chose, each one on its own (a dead peer's ICMP
        error must not stop the datagram to the others)."""
        port = self.conn.port
        for address in self._tx_addresses:
            for _ in range(2):  # a ConnectionRefusedError may be a pending error from an earlier send
                try:
                    port.sendto(buf, address)
                    break
                except ConnectionRefusedError:
                    continue
                except OSError:
                    break

    def _ground_addresses(self) -> list:
        """udpin: the addresses that sent a GCS HEARTBEAT within PEER_TIMEOUT_S (telemetry goes there)."""
        now = time.monotonic()
        heard = list(self._gcs_addresses.items())  # one C call: the receive thread may add meanwhile
        stale = [a for a, t in heard if now - t > PEER_TIMEOUT_S]
        for a in stale:
            self._gcs_addresses.pop(a, None)
        return [a for a, t in heard if now - t <= PEER_TIMEOUT_S]

    def _destinations(self, to) -> tuple:
        """``to`` (DEFAULT, GROUND, one address, or a frozenset of addresses) as a tuple of addresses;
        DEFAULT from the thread sending a stream is that stream's destinations (``_stream.to``)."""
        replying = threading.get_ident() == self._rx_ident
        if to == DEFAULT:
            to = self._rx_address if replying else getattr(self._stream, "to", None) or GROUND
        if isinstance(to, frozenset):
            return tuple(to)
        if to != GROUND:
            return (to,) if to is not None else ()
        addresses = self._ground_addresses()
        if replying and self._rx_address is not None and self._rx_address not in addresses:
            addresses.append(self._rx_address)
        return tuple(addresses)

    def _allowed(self, buckets: dict, key, rate: float, burst: float) -> bool:
        """Rate limit per peer ``key``; the table of peers is bounded (the oldest entries go)."""
        bucket = buckets.get(key)
        if bucket is None:
            if len(buckets) >= 1024:
                for k in list(buckets)[:256]:
                    del buckets[k]
            bucket = buckets[key] = _Bucket(rate, burst)
        return bucket.take()

    def _on_heartbeat(self, msg, src) -> None:
        if not self._listed(src[0]):
            return  # mavlink.gcs_sysids is set and this system is not in it: not a ground station
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            now = time.monotonic()
            self._gcs_heartbeat = now
            last = self._gcs_peers.get(src)
            self._gcs_peers[src] = now
            if self._rx_address is not None:
                if self._rx_address not in self._gcs_addresses:
                    last = None  # a new address of a known ground station: greet it too
                self._gcs_addresses[self._rx_address] = now
            if src in self._held:
                self._release_held(src)  # a state change that came just before this first heartbeat
            if (last is None or now - last > 3.0) and self.config.heartbeat_on_new_peer:
                self._send_heartbeat(self.vehicle.telemetry())
            if last is None or now - last > 3.0:
                for problem in self.state_problems:
                    self._status(problem.short(), mavlink.MAV_SEVERITY_CRITICAL)
                if self.config.signing_key is None:
                    self._status(SIGNING_OFF_WARNING, mavlink.MAV_SEVERITY_WARNING)

    def _is_ground_station(self, src: tuple[int, int]) -> bool:
        """``src`` sent a GCS HEARTBEAT within PEER_TIMEOUT_S."""
        t = self._gcs_peers.get(src)
        return t is not None and time.monotonic() - t <= PEER_TIMEOUT_S

    #: message type -> handler, merged into MavlinkServer._handlers
    PEER_HANDLERS = {
        "HEARTBEAT": _on_heartbeat,
    }
