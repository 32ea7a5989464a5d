"""Parameter studies: a sweep spec (TOML) expanded into content-hashed cases, run on a local
process pool or a Dask cluster, each case recorded atomically so that a rerun resumes.

``qpucm sweep SPEC --out DIR [--workers N] [--dask ADDRESS]`` and ``qpucm sweep --report DIR``.
"""

from .cases import Case, expand
from .runner import SweepInterrupted, SweepOutcome, run_sweep
from .spec import GRID_FIELDS, RANDOM_FIELDS, RandomBlock, Range, SweepSpec, load_spec, loads_spec

__all__ = [
    "Case",
    "GRID_FIELDS",
    "RANDOM_FIELDS",
    "RandomBlock",
    "Range",
    "SweepInterrupted",
    "SweepOutcome",
    "SweepSpec",
    "expand",
    "load_spec",
    "loads_spec",
    "run_sweep",
]
