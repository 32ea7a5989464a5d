"""Paths for the tool tip, in the incision frame R_r, parameterised by arc length [m].

Every path is a dense polyline (:class:`Path`); :class:`PathTracker` follows one with
monotone progress.
"""

from .concat import concat
from .helix import Helix
from .line import Line
from .path import Path, PathPoint, PathTracker
from .polyline import Polyline
from .spiral import Spiral
from .text import text

__all__ = ["Helix", "Line", "Path", "PathPoint", "PathTracker", "Polyline", "Spiral", "concat", "text"]
