"""MAVLink FTP (a mixin of :class:`~autopilot.links.mavlink.server.MavlinkServer`): every request is
NAKed at once, so that ground stations that try FTP first (MAVProxy: parameters) fall back without
waiting for a timeout.
"""

from __future__ import annotations

import struct



FTP_OPCODE_NAK = 129
FTP_ERR_FAIL = 1
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_ERR_FILE_NOT_FOUND = 10


class FtpProtocol:
    """FILE_TRANSFER_PROTOCOL: a NAK for every opcode."""

    # -- FTP -----------------------------------------------------------------------------------
    def _on_ftp(self, msg, src) -> None:
        if msg.target_system not in (0, self.config.system_id):
            return
        pl = bytes(msg.payload)
        if len(pl) < 12:
            return
        seq, session, opcode = struct.unpack_from("<HBB", pl, 0)
        err = FTP_ERR_FILE_NOT_FOUND if opcode in (3, 4, 6, 7, 9, 10, 11, 13, 14, 15) else FTP_ERR_UNKNOWN_COMMAND
        reply = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, FTP_OPCODE_NAK, 1, opcode, 0, 0, 0)
        reply += bytes([err])
        reply = list(reply + bytes(251 - len(reply)))
        self._send(lambda m: m.file_transfer_protocol_send(0, src[0], src[1], reply))

    #: message type -> handler, merged into MavlinkServer._handlers
    FTP_HANDLERS = {
        "FILE_TRANSFER_PROTOCOL": _on_ftp,
    }
