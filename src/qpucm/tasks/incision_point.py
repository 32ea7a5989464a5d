"""Normalise an incision given as a point or as a frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import pose, vector


def as_incision_frame(name: str, value: ArrayLike | pin.SE3) -> pin.SE3:
    """The incision frame R_r in the world: a pose, or a point (3,) [m] with R_r parallel to the world."""
    if isinstance(value, pin.SE3) or np.shape(value) == (4, 4):
        return pose(name, value)
    return pin.SE3(np.eye(3), vector(name, value, 3))
