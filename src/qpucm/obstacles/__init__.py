"""Anatomy: obstacles in the incision frame R_r (coal geometry) and the distances to them.

``Sphere``, ``Capsule``, ``Cylinder``, ``Box``, ``Mesh`` (a convex hull) and :func:`mesh_file`
(STL/OBJ). Obstacles go in :attr:`Scenario.obstacles <qpucm.Scenario.obstacles>`; the
``clearance`` task keeps the tool's body (and a robot's) away from them.
"""

from .distance import Witness, witness
from .mesh_file import mesh_file
from .shapes import Box, Capsule, Cylinder, Mesh, Obstacle, Sphere
from .tool_clearance import Pair, ToolClearance

__all__ = [
    "Box",
    "Capsule",
    "Cylinder",
    "Mesh",
    "Obstacle",
    "Pair",
    "Sphere",
    "ToolClearance",
    "Witness",
    "mesh_file",
    "witness",
]
