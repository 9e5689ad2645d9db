"""An MCAP file of JSON messages with JSON-schema channels, written in time order.

MCAP (https://mcap.dev) is what PlotJuggler and Foxglove open natively. Every channel here has a
JSON schema (``encoding: jsonschema``) describing a flat object, and every message is a JSON
object; numbers are SI, as in the rest of the project, and each schema's ``description`` says the
units. Times are nanoseconds on the run's clock (see :mod:`autopilot.logs.export`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Iterable

import orjson
from mcap.writer import CompressionType, Writer


@dataclass(frozen=True)
class Channel:
    """A topic with its schema: ``fields`` maps a field name to its JSON type ("number", "string", ...)."""

    topic: str
    schema_name: str
    fields: dict[str, str]
    description: str = ""

    def json_schema(self) -> dict[str, Any]:
        return {"type": "object", "title": self.schema_name, "description": self.description,
                "properties": {k: {"type": v} for k, v in self.fields.items()}}


@dataclass(order=True)
class Record:
    """One message: ``log_time_ns`` orders the file; ``seq`` keeps equal times in source order."""

    log_time_ns: int
    seq: int
    topic: str = field(compare=False)
    data: dict[str, Any] = field(compare=False)


def write_mcap(path: Path | str, channels: Iterable[Channel], records: Iterable[Record]) -> dict[str, int]:
    """Write ``records`` (any order) to ``path`` sorted by time; returns the message count per topic.

    A record whose topic has no channel is an error (ValueError), not dropped. Messages are
    serialised with orjson (a tenth of ``json.dumps``' cost: a 200 s run has 100,000 of them); a
    non-finite number, which the sources already turn into None, would be written as null.
    """
    chans = {c.topic: c for c in channels}
    ordered = sorted(records)
    counts = {t: 0 for t in chans}
    with open(path, "wb") as fh:
        writer = _start(fh)
        ids = _register(writer, chans.values())
        for seq, rec in enumerate(ordered):
            if rec.topic not in ids:
                raise ValueError(f"record for topic {rec.topic!r}, which has no channel")
            writer.add_message(channel_id=ids[rec.topic], log_time=rec.log_time_ns, publish_time=rec.log_time_ns,
                               sequence=seq, data=orjson.dumps(rec.data))
            counts[rec.topic] += 1
        writer.finish()
    return counts


def _start(fh: BinaryIO) -> Writer:
    writer = Writer(fh, compression=CompressionType.ZSTD)
    writer.start(profile="", library="auv-autopilot")
    return writer


def _register(writer: Writer, channels: Iterable[Channel]) -> dict[str, int]:
    ids = {}
    for ch in channels:
        sid = writer.register_schema(name=ch.schema_name, encoding="jsonschema",
                                     data=json.dumps(ch.json_schema()).encode())
        ids[ch.topic] = writer.register_channel(topic=ch.topic, message_encoding="json", schema_id=sid)
    return ids
