"""The AUV plant as an FMU (FMI 2.0 / 3.0, Co-Simulation + Model Exchange), written in C.

* :func:`build_fmu` / :func:`cached_fmu` (plant_fmu.build): compile and package with gcc alone.
* :class:`FmuPlant` (plant_fmu.plant): PythonPlant's interface over an fmpy co-simulation loop.
* ``auv-fmu build [--fmi 2|3] [-o PATH]`` (plant_fmu.cli).
"""

from .build import BuildError, build_fmu, cached_fmu
from .plant import FmuError, FmuPlant

__all__ = ["BuildError", "FmuError", "FmuPlant", "build_fmu", "cached_fmu"]
