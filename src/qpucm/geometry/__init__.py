"""Tool geometry in the end-effector frame R_e."""

from .curved_tool import CurvedTool
from .spline_tool import SplineTool
from .straight_tool import StraightTool
from .tool import Tool, ToolPoint

__all__ = [
    "CurvedTool",
    "SplineTool",
    "StraightTool",
    "Tool",
    "ToolPoint",
]
