"""A survey's polygon in its YAML mission file: ``survey: {polygon: [[north, east], ...]}`` (metres
from the origin), written by ``auv-mission survey`` beside the items and drawn by ``auv-mission plot``.
The vehicle never reads it (it flies the items); a WPL or .plan file has no place for it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import yaml

from mission import formats

Point = tuple[float, float]  # north, east [m]


def section(polygon: Sequence[Point]) -> dict:
    """The YAML sections that record ``polygon`` (for :func:`mission.formats.format_yaml`)."""
    return {"survey": {"polygon": [[float(n), float(e)] for n, e in polygon]}}


def load_polygon(path: Path | str) -> list[Point]:
    """The survey polygon a YAML mission keeps under ``survey.polygon``; empty for any other file or
    a mission without one. FormatError naming the file and the key when it is malformed."""
    p = Path(path)
    if formats.detect_format(p) != "yaml":
        return []
    try:
        doc = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError):
        return []  # loading the mission reports the file itself
    survey = doc.get("survey") if isinstance(doc, dict) else None
    if not isinstance(survey, dict) or "polygon" not in survey:
        return []
    poly = survey["polygon"]
    if not (isinstance(poly, list) and len(poly) >= 3 and all(_is_pair(v) for v in poly)):
        raise formats.FormatError(f"{p}: survey.polygon: expected a list of at least 3 [north, east] pairs (metres)")
    return [(float(n), float(e)) for n, e in poly]


def _is_pair(v) -> bool:
    return isinstance(v, list) and len(v) == 2 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
