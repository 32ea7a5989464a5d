"""A word's glyph outlines as one connected path."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import MAX_COORDINATE, choice, positive, vector, within
from ..errors import InvalidArgumentError
from .path import Path, check_vertices

if TYPE_CHECKING:
    from matplotlib.font_manager import FontProperties

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
_NAMES = ("x", "y", "z", "-x", "-y", "-z")
_SIZE = 1e4  # TextPath size [font units]: large, so that curves are flattened finely
#: Most characters of a word.
MAX_CHARACTERS = 100


def _direction(name: str, value: str | ArrayLike) -> NDArray[np.float64]:
    """A unit vector from an axis name ("y", "-z", ...) or a (3,) vector."""
    if isinstance(value, str):
        key = choice(name, value, _NAMES)
        return np.array(_AXES[key[-1]]) * (-1.0 if key[0] == "-" else 1.0)
    v = vector(name, value, 3)
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise InvalidArgumentError(name, "a non-zero direction", value)
    return v / norm


def _font(font: FontProperties | str | None) -> FontProperties:
    from matplotlib.font_manager import FontProperties

    if font is None:
        return FontProperties()
    if isinstance(font, FontProperties):
        return font
    if isinstance(font, str):
        if not os.path.isfile(font):
            return FontProperties(family=font)
        from matplotlib.ft2font import FT2Font

        try:
            FT2Font(font)  # FreeType's RuntimeError for a file that is not a font, here rather than mid-layout
        except (RuntimeError, OSError) as e:
            expected = f"a font file FreeType can read (TrueType, OpenType): {e}"
            raise InvalidArgumentError("font", expected, font) from None
        return FontProperties(fname=font)
    raise InvalidArgumentError("font", "None, a font family or file name, or a FontProperties", font)


def outlines(word: str, height: float, font: FontProperties | str | None = None) -> list[NDArray[np.float64]]:
    """Closed glyph outlines (M_i, 2) [m] of ``word`` in reading order, cap height ``height``.

    Coordinates are (right, up) in the text's plane, with the bounding box centred on 0.
    """
    from matplotlib.textpath import TextPath

    if not isinstance(word, str) or not word.strip():
        raise InvalidArgumentError("word", "a non-empty string", word)
    if len(word) > MAX_CHARACTERS:
        raise InvalidArgumentError("word", f"a string of at most {MAX_CHARACTERS} characters", word)
    height = within("height", positive("height", height), None, MAX_COORDINATE, "m", "a height")
    prop = _font(font)
    polys = [np.asarray(p, dtype=float) for p in TextPath((0, 0), word, size=_SIZE, prop=prop).to_polygons()]
    polys = [p for p in polys if len(p) >= 3]
    if not polys:
        raise InvalidArgumentError("word", "a string with at least one visible glyph", word)
    cap = TextPath((0, 0), "H", size=_SIZE, prop=prop).get_extents().height
    allpts = np.vstack(polys)
    centre = (allpts.min(axis=0) + allpts.max(axis=0)) / 2.0
    return [(p - centre) * (height / cap) for p in polys]


def text(
    word: str,
    height: float,
    start: ArrayLike = (0.0, 0.0, 0.0),
    normal: str | ArrayLike = "y",
    up: str | ArrayLike = "z",
    font: FontProperties | str | None = None,
    ds: float = 5e-5,
) -> Path:
    """Path [m] in R_r tracing the glyph outlines of ``word`` (matplotlib ``TextPath``).

    The cap height is ``height`` [m]; the text lies in the plane normal to ``normal`` through
    ``start``, its bounding box centred on ``start``, "up" along ``up`` and reading along
    ``up x normal`` (it reads correctly seen from the +normal side). Each outline is one closed
    stroke; consecutive strokes are joined by straight travel segments, in reading order.
    Vertices are at most ``ds`` [m] apart. ``font``: None (matplotlib's default, DejaVu Sans),
    a family name, a font file, or a ``FontProperties``. ``normal`` and ``up`` are axis names
    ("x", "-y", ...) or vectors, and must be perpendicular. At most 100 characters, 10^6 vertices.
    """
    o = vector("start", start, 3)
    n = _direction("normal", normal)
    u = _direction("up", up)
    if abs(float(n @ u)) > 1e-9:
        raise InvalidArgumentError("up", "a direction perpendicular to normal", up)
    ds = positive("ds", ds)
    xy = np.vstack(outlines(word, height, font))
    right = np.cross(u, n)
    path = Path(o + np.outer(xy[:, 0], right) + np.outer(xy[:, 1], u))
    check_vertices("height", height, path.length + len(path.points) * ds, ds, "a text")
    return path.resampled(ds)
