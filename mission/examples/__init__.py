"""Example missions shipped with the package (``box.yaml``: the default box-shaped 3-D mission)."""

from pathlib import Path

EXAMPLES_DIR = Path(__file__).resolve().parent


def example_path(name: str = "box.yaml") -> Path:
    """Path of an example mission file, e.g. ``example_path("box.yaml")``."""
    p = EXAMPLES_DIR / name
    if not p.exists():
        raise FileNotFoundError(f"no example mission {name!r} in {EXAMPLES_DIR}")
    return p
