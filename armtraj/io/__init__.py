"""Result files: JSON and CSV writers and readers, atomic multi-file writes, output directories,
extraction CSV, OpenSim .mot files (public namespace)."""

from armtraj.io.results import *  # noqa: F401,F403
from armtraj.io.results import __all__ as _results_all
from armtraj.io.extraction import *  # noqa: F401,F403
from armtraj.io.extraction import __all__ as _extraction_all
from armtraj.io import opensim  # noqa: F401,E402  (armtraj.io.opensim.write_mot: OpenSim .mot files)

__all__ = [*_results_all, *_extraction_all]
