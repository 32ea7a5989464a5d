"""Scenario files: a :class:`~qpucm.Scenario` written in TOML, in millimetres and degrees.

Keys say their unit (``length_mm``, ``rpy_deg``, ``v_tis_mm_s``); keys without a suffix are SI
as in :class:`~qpucm.Scenario` (``lam`` [1/s], ``dt`` [s]) or plain numbers (``turns``)::

    name = "my-helix"            # default: the file's stem
    description = "..."
    mode = "rcm"                 # "rcm" (default) | "ucm"
    base = "paper-rcm-helix"     # optional: start from a built-in scenario, override what follows
    [tool]                       # required without base
    kind = "straight"            # length_mm | "curved": radius_mm, arc_length_mm | "spline": points_mm
    length_mm = 100
    diameter_mm = 1.0            # optional, the body kept clear; or base_diameter_mm, tip_diameter_mm
    [incision]                   # R_r in the world; default the identity
    position_mm = [0, 0, 0]
    rpy_deg = [-90, 0, 0]        # pin.rpy.rpyToMatrix(roll, pitch, yaw); r_y down, as the built-ins
    [start]                      # oMe; default aligned_start(tool, incision, offset_mm = 2)
    offset_mm = 2.0              # or: position_mm = [...], rpy_deg = [...] (O_e in the world)
    [[path]]                     # required without base; segments in R_r, in order
    kind = "line"
    end_mm = [0, 13, 0]
    [[obstacle]]                 # optional, any number up to Scenario.MAX_OBSTACLES; shapes in R_r
    kind = "sphere"
    radius_mm = 3
    center_mm = [5, 21, 0]
    [gains]                      # any numeric Scenario field, SI or with its unit suffix
    lam = 1.0                    # e.g. v_tis_mm_s, d_min_mm, path_window_mm, d_safety_mm, d_influence_mm
    [ucm]                        # d_min_mm, d_max_mm, d_cri_mm (or SI), weight, damping
    [stack]                      # optional: levels per phase key, built-in task names (default: the paper's)
    inside = [["rcm"], ["path_following"], ["posture"]]   # a level: a name or an array of names
    on_robot = [["no_spin"]]     # levels appended on a robot; [stack.hard]: phase key -> hard tasks
    [run]                        # CLI defaults: robot ("none"), backend, solver, projector
    [robot]                      # instead of [run] robot: name = "ur5", or urdf = "arm.urdf" (next to
    mount_frame = "tool0"        # the file), mount_frame, mount_offset_mm, mount_rpy_deg, locked_joints,
                                 # package_dirs (its package:// meshes; relative: to the file)

Path segments (``path[0]`` is the first ``[[path]]``). The "current end" is ``O_r = (0, 0, 0)``
before the first segment, then the end of the previous one; a segment that does not start
there is joined to it by straight travel (:func:`~qpucm.paths.concat`).

- ``line``: ``end_mm``, from ``start_mm`` (default the current end).
- ``helix``: ``radius_mm``, ``pitch_mm``, ``turns``; optional ``radius_end_mm`` (conical),
  ``axis`` ("y"), ``phase_deg``, ``center_mm`` (a point of the axis; default the current end).
- ``spiral``: ``radius_mm``, ``turns``; optional ``radius_start_mm``, ``axis``, ``phase_deg``,
  ``center_mm`` (default the current end).
- ``polyline``: ``points_mm`` (absolute, in R_r); optional ``corner_radius_mm``.
- ``text``: ``word``, ``height_mm`` (cap height); optional ``center_mm`` (default the current end),
  ``normal`` ("y"), ``up`` ("z"), ``font``.
- ``csv``: ``file`` (relative to the TOML file) with a header row naming ``x_mm, y_mm, z_mm``
  (other columns are ignored), one point per row, as a polyline; optional ``corner_radius_mm``.

Obstacles (``obstacle[0]`` is the first ``[[obstacle]]``), placed in R_r, each with an optional
``name`` (default "<kind> <index>", a file's stem):

- ``sphere``: ``radius_mm``, ``center_mm``.
- ``capsule`` (the points within ``radius_mm`` of the segment ``a_mm`` -> ``b_mm``: a vessel) and
  ``cylinder`` (flat ends): ``radius_mm``, ``a_mm``, ``b_mm``.
- ``box``: ``size_mm`` (3 sides), ``center_mm``; optional ``rpy_deg``.
- ``mesh``: ``vertices_mm`` (its convex hull, in its own frame); optional ``center_mm``, ``rpy_deg``.
- ``file``: ``file`` (STL or OBJ relative to the TOML file, its convex hull); optional ``scale``
  (mm per file unit, default 1: the file is in mm), ``center_mm``, ``rpy_deg``.

Dimensions are in [0.01, 10000] mm, points within 10000 mm of O_r; an obstacle holding O_r, or one the
tool's body is inside at the start, is refused as ``obstacle[i]``. With obstacles the default stack
is :data:`~qpucm.CLEARANCE_STACK` (a ``[stack]`` must name ``clearance``).

With ``base`` every table is optional and replaces the base's: ``[tool]`` (with its diameter),
``[incision]``, ``[[path]]`` and ``[[obstacle]]`` as a whole (``obstacle = []``, before the
first table: none), gains key by key. The start is the base's unless ``[tool]``,
``[incision]`` or ``[start]`` is given. The base's paper figures and sweep are kept only when the
file changes nothing but ``name``, ``description`` and ``[run]``.

Every error is a :class:`ScenarioFileError` (a ``ValueError``) whose message is one line,
``<file>: <field>: expected <what>, got <value>``. The full format: ``examples/README.md``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import pathlib
import re
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np
import pinocchio as pin

from . import scenarios
from ._validate import MAX_POINTS, power_text, range_text
from .errors import InvalidArgumentError
from .geometry import CurvedTool, SplineTool, StraightTool, Tool
from .hierarchy import BACKENDS, PROJECTORS
from .hierarchy.hqp import solver_names
from .obstacles import Box, Capsule, Cylinder, Mesh, Obstacle, Sphere, mesh_file, shapes
from .obstacles.mesh_file import MAX_FILE_BYTES
from .obstacles.shapes import MAX_SIZE, MAX_VERTICES
from .paths import Helix, Line, Path, Polyline, Spiral, concat, text
from .robots import ROBOTS, UrdfArm
from .scenario import LIMITS, MAX_OBSTACLES, Scenario, aligned_start, check_field, check_relations
from .stack import CLEARANCE_STACK, PAPER_STACK, PHASE_KEYS, Stack
from .tasks.registry import BUILTIN_TASKS
from .toml_table import (
    DEG,
    MISSING,
    MM,
    RUNAWAY,
    UNIT_SCALE,
    ScenarioFileError,
    TomlTable,
    is_number,
    parse_toml,
    read_text,
)

__all__ = [
    "RunOptions",
    "ScenarioFileError",
    "load_any",
    "load_file",
    "load_file_with_run",
    "loads",
    "loads_with_run",
    "parse_toml",
    "read_text",
]

# numeric Scenario fields: the unit suffix a file may use instead of SI
NUMERIC_FIELDS = {
    **dict.fromkeys(("lam", "gamma", "beta", "ucm_damping", "dt", "duration", "stall_time"), ""),
    **dict.fromkeys(("d_min", "d_max", "d_cri", "approach_tolerance", "path_window", "lost_distance"), "_mm"),
    **dict.fromkeys(("d_influence", "d_safety"), "_mm"),
    **dict.fromkeys(("v_tis", "max_linear_speed", "clearance_speed"), "_mm_s"),
    **dict.fromkeys(("angle_tolerance", "lost_angle"), "_deg"),
    "max_angular_speed": "_deg_s",
    "max_tilt": "_deg",  # the tilt task's limit
    "max_depth": "_mm",  # the depth task's limit
}
TOP_KEYS = (
    "name", "description", "mode", "base",
    "tool", "incision", "start", "path", "obstacle", "gains", "ucm", "stack", "run", "robot",
)  # fmt: skip
_TOOL_KEYS = {"straight": ("length_mm",), "curved": ("radius_mm", "arc_length_mm"), "spline": ("points_mm",)}
_DIAMETER_KEYS = ("diameter_mm", "base_diameter_mm", "tip_diameter_mm")
_OBSTACLE_KEYS = {
    "sphere": ("radius_mm", "center_mm"),
    "capsule": ("radius_mm", "a_mm", "b_mm"),
    "cylinder": ("radius_mm", "a_mm", "b_mm"),
    "box": ("size_mm", "center_mm", "rpy_deg"),
    "mesh": ("vertices_mm", "center_mm", "rpy_deg"),
    "file": ("file", "scale", "center_mm", "rpy_deg"),
}
# the obstacle constructors' argument names that are not a key (nor a key less its unit suffix)
_OBSTACLE_ARGUMENTS = {"a, b": "b_mm", "size": "size_mm", "size[0]": "size_mm", "size[1]": "size_mm",
                       "size[2]": "size_mm", "path": "file"}  # fmt: skip
_PATH_KEYS = {
    "line": ("end_mm", "start_mm"),
    "helix": ("radius_mm", "pitch_mm", "turns", "radius_end_mm", "axis", "phase_deg", "center_mm"),
    "spiral": ("radius_mm", "turns", "radius_start_mm", "axis", "phase_deg", "center_mm"),
    "polyline": ("points_mm", "corner_radius_mm"),
    "text": ("word", "height_mm", "center_mm", "normal", "up", "font"),
    "csv": ("file", "corner_radius_mm"),
}
_CSV_COLUMNS = ("x_mm", "y_mm", "z_mm")
_UNIT = {"_mm": "mm", "_mm_s": "mm/s", "_deg": "deg", "_deg_s": "deg/s"}
#: Smallest tool dimension [mm]: a smaller one is most likely a value in metres.
MIN_TOOL_MM = 1.0
#: Range of a tool diameter [mm] (the paper's tip is 0.5 mm; :class:`~qpucm.geometry.ToolBody` takes <= 50).
MIN_DIAMETER_MM, MAX_DIAMETER_MM = 0.05, 50.0
#: Range of an obstacle dimension (a radius, a side) [mm]; the largest is :data:`qpucm.obstacles.shapes.MAX_SIZE`.
MIN_OBSTACLE_MM, MAX_OBSTACLE_MM = 0.01, MAX_SIZE / MM


@dataclass(frozen=True)
class RunOptions:
    """The ``[run]`` table (and ``[robot]``): defaults for :func:`qpucm.simulate` on the command line."""

    robot: str | UrdfArm | None = None
    backend: str = "projection"
    solver: str | None = None
    projector: str = "exact"


def _tool(t: TomlTable) -> tuple[Tool, tuple[float, float] | None]:
    """The ``[tool]`` table: the tool and its body's ``(base, tip)`` diameters [m] (None: the paper's)."""
    kind = t.choice("kind", tuple(_TOOL_KEYS))
    t.check(("kind", *_TOOL_KEYS[kind], *_DIAMETER_KEYS), f"a key of a {kind} [tool]")
    diameters = _diameters(t)
    for key in _TOOL_KEYS[kind][:2] if kind != "spline" else ():
        mm = t.number(key, sign=">0")
        if mm < MIN_TOOL_MM:
            hint = f" (is {mm:g} in m? that is {mm * 1e3:g} mm)" if mm * 1e3 >= MIN_TOOL_MM else ""
            raise t.fail(key, f"a tool dimension >= {MIN_TOOL_MM:g} mm{hint}")
    with t.blame():
        if kind == "straight":
            return StraightTool(t.number("length_mm") * MM), diameters
        if kind == "curved":
            return CurvedTool(t.number("radius_mm") * MM, t.number("arc_length_mm") * MM), diameters
        return SplineTool(t.points("points_mm")), diameters


def _diameters(t: TomlTable) -> tuple[float, float] | None:
    """``diameter_mm``, or ``base_diameter_mm`` and ``tip_diameter_mm``, in m (None if neither)."""
    given = [k for k in _DIAMETER_KEYS if k in t.data]
    if not given:
        return None
    if "diameter_mm" in given:
        if len(given) > 1:
            raise t.fail(given[1], "either diameter_mm or base_diameter_mm and tip_diameter_mm, not both")
        d = _dimension(t, "diameter_mm", MIN_DIAMETER_MM, MAX_DIAMETER_MM, "a tool diameter")
        return d, d
    base, tip = (_dimension(t, k, MIN_DIAMETER_MM, MAX_DIAMETER_MM, "a tool diameter") for k in _DIAMETER_KEYS[1:])
    return base, tip


def _dimension(t: TomlTable, key: str, low: float, high: float, what: str) -> float:
    """A number of mm in ``[low, high]``, in m; below ``low`` with a hint if it reads as metres."""
    mm = t.number(key, sign=">0")
    if not low <= mm <= high:
        hint = f" (is {mm:g} in m? that is {mm * 1e3:g} mm)" if low <= mm * 1e3 <= high else ""
        raise t.fail(key, f"{what} in [{low:g}, {high:g}] mm{hint}")
    return mm * MM


def point_field(t: TomlTable, key: str, default: Any = MISSING) -> np.ndarray:
    """A point [m] (``key`` in mm) within :data:`MAX_OBSTACLE_MM` of the origin of its frame."""
    p = t.vector(key, default)
    if np.max(np.abs(p)) > MAX_SIZE:
        raise t.fail(key, f"a point within {MAX_OBSTACLE_MM:g} mm of O_r, in R_r [mm]")
    return p


def _obstacles(file: str, data: object, folder: FilePath) -> tuple[Obstacle, ...]:
    """The ``[[obstacle]]`` tables (``obstacle = []``: none), counted before any is built."""
    if not (isinstance(data, list) and all(isinstance(d, dict) for d in data)):
        raise ScenarioFileError(file, "obstacle", "[[obstacle]] tables (an array of tables)", data)
    if len(data) > MAX_OBSTACLES:
        raise ScenarioFileError(file, "obstacle", f"at most {MAX_OBSTACLES} [[obstacle]] tables", f"{len(data)} tables")
    return tuple(_obstacle(TomlTable(file, f"obstacle[{i}]", d), i, folder) for i, d in enumerate(data))


def _obstacle(t: TomlTable, index: int, folder: FilePath) -> Obstacle:
    """One ``[[obstacle]]``: a shape in mm and degrees, placed in R_r."""
    kind = t.choice("kind", tuple(_OBSTACLE_KEYS))
    t.check(("kind", "name", *_OBSTACLE_KEYS[kind]), f"a key of a {kind} [[obstacle]]")
    name = t.string("name") if "name" in t.data else None
    if name is not None and not name.strip():
        raise t.fail("name", "a non-empty name")
    label = name or f"{kind} {index}"
    rpy = t.vector("rpy_deg", np.zeros(3), DEG)
    with t.blame(_OBSTACLE_ARGUMENTS):
        if kind == "sphere":
            return Sphere(_size(t, "radius_mm", "a radius"), point_field(t, "center_mm"), label)
        if kind in ("capsule", "cylinder"):
            shape = Capsule if kind == "capsule" else Cylinder
            radius, a, b = _size(t, "radius_mm", "a radius"), point_field(t, "a_mm"), point_field(t, "b_mm")
            if np.linalg.norm(b - a) <= 1e-9:
                raise t.fail("b_mm", "an axis end point distinct from a_mm")
            return shape(radius, a, b, label)
        if kind == "box":
            return Box(_sides(t), point_field(t, "center_mm"), rpy, label)
        if kind == "mesh":
            return Mesh(_vertices(t), point_field(t, "center_mm", np.zeros(3)), rpy, label)
        return _mesh(t, folder, point_field(t, "center_mm", np.zeros(3)), rpy, name)


def _size(t: TomlTable, key: str, what: str) -> float:
    return _dimension(t, key, MIN_OBSTACLE_MM, MAX_OBSTACLE_MM, what)


def _sides(t: TomlTable) -> np.ndarray:
    """``size_mm``: three side lengths [m]."""
    v = t.get("size_mm")
    if not (isinstance(v, list) and len(v) == 3 and all(is_number(x) for x in v)):
        raise t.fail("size_mm", "an array of 3 numbers")
    low, high = MIN_OBSTACLE_MM, MAX_OBSTACLE_MM
    if not all(low <= x <= high for x in v):
        raise t.fail("size_mm", f"3 side lengths in [{low:g}, {high:g}] mm")
    return np.array(v, dtype=float) * MM


def _vertices(t: TomlTable) -> np.ndarray:
    """``vertices_mm``: at least 4 and at most :data:`~qpucm.obstacles.shapes.MAX_VERTICES` points [m]
    (counted before they are read)."""
    v = t.get("vertices_mm")
    if isinstance(v, list) and len(v) > MAX_VERTICES:
        expected = f"at most {power_text(MAX_VERTICES)} vertices"
        raise ScenarioFileError(t.file, t.at("vertices_mm"), expected, f"{len(v)} points")  # not their repr
    if not (isinstance(v, list) and len(v) >= 4):
        raise t.fail("vertices_mm", f"an array of 4 to {power_text(MAX_VERTICES)} points [x, y, z]")
    if not all(isinstance(p, list) and len(p) == 3 and all(map(is_number, p)) for p in v):
        raise t.fail("vertices_mm", "an array of points [x, y, z] (3 numbers each)")
    pts = np.array(v, dtype=float)
    if np.max(np.abs(pts)) > MAX_OBSTACLE_MM:
        raise t.fail("vertices_mm", f"points within {MAX_OBSTACLE_MM:g} mm of the mesh's origin")
    return pts * MM


def _mesh(t: TomlTable, folder: FilePath, center: np.ndarray, rpy: np.ndarray, name: str | None) -> Mesh:
    """A mesh file's convex hull; its size is checked before it is read."""
    written = t.string("file")
    scale = t.number("scale", 1.0, ">0")
    path = folder / written
    if not path.is_file():
        raise t.fail("file", f"an existing mesh file, STL or OBJ (looked for {path})")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise t.fail("file", f"a mesh file of at most {MAX_FILE_BYTES // 2**20} MiB ({written} is {size} bytes)")
    try:
        return mesh_file(path, scale * MM, center, rpy, name)
    except InvalidArgumentError as e:
        if e.argument == "path":  # its value: "<path> (<the loader's reason>)"
            reason = str(e.value).removeprefix(f"{path} (").removesuffix(")")
            raise t.fail("file", f"a mesh file coal can read, STL or OBJ ({written}: {reason})") from None
        if e.argument == "vertices":  # too many, too few (the value is their shape), too far or flat
            counted = isinstance(e.value, str) and e.value.startswith("shape")
            got = f"{written}: {e.value}" if counted else written
            what = f"a mesh of 4 to {power_text(shapes.MAX_VERTICES)} vertices" if counted else e.expected
            expected = f"{what} (at scale = {scale:g} mm per file unit)"
            raise ScenarioFileError(t.file, t.at("file"), expected, got) from None
        raise


def _pose(t: TomlTable) -> pin.SE3:
    rpy = t.vector("rpy_deg", np.zeros(3), DEG)
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), t.vector("position_mm", np.zeros(3)))


def _csv_points(t: TomlTable, folder: FilePath) -> np.ndarray:
    name = t.string("file")
    file = folder / name
    if not file.is_file():
        raise t.fail("file", f"an existing CSV file (looked for {file})")
    rows: list[list[str]] = []
    try:
        with file.open(newline="", encoding="utf-8-sig") as f:
            for row in csv.reader(f):
                rows.append(row)
                if len(rows) > MAX_POINTS + 1:
                    raise t.fail("file", f"at most {power_text(MAX_POINTS)} points in {name}")
    except UnicodeDecodeError as e:
        raise t.fail("file", f"a UTF-8 CSV file ({name}: {e.reason} at byte {e.start}; save it as UTF-8)") from None
    except (OSError, csv.Error) as e:
        raise t.fail("file", f"a readable CSV file ({name}: {e})") from None
    header = [c.strip() for c in rows[0]] if rows else []
    if not set(_CSV_COLUMNS) <= set(header):
        expected = f"a header row naming {', '.join(_CSV_COLUMNS)} in {name}"
        raise ScenarioFileError(t.file, t.at("file"), expected, rows[0] if rows else "an empty file")
    cols = [header.index(c) for c in _CSV_COLUMNS]
    pts = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        try:
            p = [float(row[c]) for c in cols]
        except (IndexError, ValueError):
            p = [math.nan]
        if not all(map(math.isfinite, p)):
            raise ScenarioFileError(
                t.file, t.at("file"), f"3 numbers {', '.join(_CSV_COLUMNS)} at {name} line {line}", row
            )
        pts.append(p)
    if len(pts) < 2:
        raise t.fail("file", f"at least 2 points in {name}")
    return np.array(pts) * MM


def _segment(t: TomlTable, end: np.ndarray, folder: FilePath) -> Path:
    """One ``[[path]]`` segment; ``end`` is the current end of the path [m], in R_r."""
    kind = t.choice("kind", tuple(_PATH_KEYS))
    t.check(("kind", *_PATH_KEYS[kind]), f"a key of a {kind} segment")
    with t.blame():
        if kind == "line":
            return Line(t.vector("start_mm", end), t.vector("end_mm"))
        if kind in ("helix", "spiral"):
            common: dict[str, Any] = {
                "turns": t.number("turns", sign=">0"),
                "start": t.vector("center_mm", end),
                "axis": t.choice("axis", ("x", "y", "z"), "y"),
                "phase": t.number("phase_deg", 0.0) * DEG,
            }
            radius = t.number("radius_mm", sign=">=0" if kind == "helix" else ">0") * MM
            if kind == "spiral":
                return Spiral(radius, radius_start=t.number("radius_start_mm", 0.0, ">=0") * MM, **common)
            r_end = t.number("radius_end_mm", radius / MM, ">=0") * MM
            return Helix(radius, t.number("pitch_mm", sign=">=0") * MM, radius_end=r_end, **common)
        if kind == "text":
            h = t.number("height_mm", sign=">0") * MM
            center, font = t.vector("center_mm", end), t.data.get("font")
            up = t.choice("up", ("x", "y", "z", "-x", "-y", "-z"), "z")
            normal = t.choice("normal", ("x", "y", "z", "-x", "-y", "-z"), "y")
            return text(
                t.string("word"), h, center, normal=normal, up=up, font=None if font is None else t.string("font")
            )
        pts = t.points("points_mm") if kind == "polyline" else _csv_points(t, folder)
        return Polyline(pts, corner_radius=t.number("corner_radius_mm", 0.0, ">=0") * MM)


def _path(file: str, data: object, folder: FilePath) -> Path:
    if not (isinstance(data, list) and data and all(isinstance(d, dict) for d in data)):
        raise ScenarioFileError(file, "path", "one or more [[path]] tables (an array of tables)", data)
    end, parts = np.zeros(3), []
    for i, d in enumerate(data):
        parts.append(_segment(TomlTable(file, f"path[{i}]", d), end, folder))
        end = parts[-1].end
    try:
        return concat(*parts)
    except InvalidArgumentError as e:
        raise ScenarioFileError(file, "path", e.expected, f"{len(data)} segments") from None


def _gains(file: str, doc: dict[str, Any]) -> tuple[dict[str, tuple[float, str]], str | None]:
    """[gains] and [ucm]: ``{field: (SI value, dotted TOML key)}`` and the UCM weight kind."""
    names = {**{f: (f, "") for f in NUMERIC_FIELDS}, **{f + u: (f, u) for f, u in NUMERIC_FIELDS.items() if u}}
    ucm = {k: v for k, v in names.items() if k.startswith(("d_min", "d_max", "d_cri"))}
    ucm["damping"] = ("ucm_damping", "")
    given: dict[str, tuple[float, str]] = {}
    weight = None
    for table, valid in (("gains", names), ("ucm", ucm)):
        t = TomlTable(file, table, doc.get(table, {}), (*valid, *(("weight",) if table == "ucm" else ())))
        for key in t.data:
            if key == "weight":
                weight = t.choice("weight", ("smooth", "paper"))
                continue
            name, unit = valid[key]
            if name in given:
                raise t.fail(key, f"{name} given once (also as {given[name][1]})")
            value = t.number(key, sign="<0" if name == "beta" else ">0")
            given[name] = (_plausible(t, key, name, unit, value), t.at(key))
    return given, weight


def _plausible(t: TomlTable, key: str, name: str, unit: str, value: float) -> float:
    """``value`` (as written, with the key's ``unit`` suffix) in SI, if it is in the field's
    :data:`~qpucm.scenario.LIMITS`; else an error in the key's unit, with a hint at the suffix
    whose unit the value reads as (``v_tis = 1.5``: ``v_tis_mm_s = 1.5``)."""
    try:
        return check_field(name, value * UNIT_SCALE[unit])
    except InvalidArgumentError as e:
        if not unit:
            alternative = NUMERIC_FIELDS[name]
            if alternative:
                try:
                    check_field(name, value * UNIT_SCALE[alternative])
                except InvalidArgumentError:
                    raise t.fail(key, e.expected) from None
                si = e.expected.split(" (is ")[0]
                raise t.fail(key, f"{si} (in {_UNIT[alternative]}? write {name}{alternative} = {value:g})") from None
            raise t.fail(key, e.expected) from None
        low, high, _, what = LIMITS[name]
        raise t.fail(key, f"{what} {range_text(low, high, _UNIT[unit], UNIT_SCALE[unit])}") from None


def _check_radii(file: str, values: dict[str, float], given: dict[str, tuple[float, str]]) -> None:
    """d_min < d_max <= d_cri, blaming the last of each pair that the file sets."""
    for lo, hi, strict in (("d_min", "d_max", True), ("d_max", "d_cri", False)):
        if values[hi] > values[lo] or (not strict and values[hi] == values[lo]):
            continue
        name, other = (hi, lo) if hi in given else (lo, hi)
        field = given[name][1]
        scale, unit = (MM, " mm") if field.endswith("_mm") else (1.0, " m")
        op = (">" if strict else ">=") if name == hi else ("<" if strict else "<=")
        expected = f"a distance {op} {other} = {values[other] / scale:g}{unit}"
        raise ScenarioFileError(file, field, expected, values[name] / scale)


def _stack(t: TomlTable) -> Stack:
    """A ``[stack]`` table: phase keys to levels of built-in task names (the others the paper's)."""
    t.check((*PHASE_KEYS, "on_robot", "hard"))
    known = tuple(BUILTIN_TASKS)

    def levels(key: str, value: object) -> tuple[tuple[str, ...], ...]:
        if not isinstance(value, list):
            raise t.fail(key, "an array of levels (a level: a task name or an array of names)")
        out = []
        for i, level in enumerate(value):
            names = [level] if isinstance(level, str) else level
            if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
                raise ScenarioFileError(t.file, f"{t.at(key)}[{i}]", "a task name or an array of task names", level)
            for name in names:
                if name not in known:
                    raise ScenarioFileError(
                        t.file, f"{t.at(key)}[{i}]", "a built-in task, one of " + ", ".join(known), name
                    )
            out.append(tuple(names))
        return tuple(out)

    given: dict[str, tuple[tuple[str, ...], ...]] = {
        key: levels(key, t.data[key]) for key in PHASE_KEYS if key in t.data
    }
    hard_table = TomlTable(t.file, t.at("hard"), t.data.get("hard", {}), PHASE_KEYS)
    hard = {
        key: tuple(name for level in levels(f"hard.{key}", [value]) for name in level)
        for key, value in hard_table.data.items()
    }
    on_robot = levels("on_robot", t.data["on_robot"]) if "on_robot" in t.data else (("no_spin",),)
    try:
        return Stack(given, hard=hard, on_robot=on_robot)
    except InvalidArgumentError as e:  # Stack names a key as stack['inside']: blame stack.inside
        key = re.match(r"(?:stack|hard)\['(\w+)'\]", e.argument)
        raise ScenarioFileError(t.file, t.at(key.group(1)) if key else t.field, e.expected, e.value) from None


def _start(file: str, doc: dict[str, Any], tool: Tool, incision: pin.SE3) -> pin.SE3:
    """[start]: an explicit oMe, or the aligned start with the tip ``offset_mm`` before O_r."""
    t = TomlTable(file, "start", doc.get("start", {}), ("offset_mm", "position_mm", "rpy_deg"))
    if "offset_mm" in t.data and len(t.data) > 1:
        raise t.fail("offset_mm", "either offset_mm or position_mm and rpy_deg, not both")
    if t.data and "offset_mm" not in t.data:
        return _pose(t)
    with t.blame():
        return aligned_start(tool, incision, t.number("offset_mm", 2.0) * MM)


def scenario_of(file: str, doc: dict[str, Any], folder: FilePath) -> tuple[Scenario, RunOptions]:
    top = TomlTable(file, "", doc)
    for key in (k for k in doc if k not in TOP_KEYS):
        what, valid = (
            ("a known table", TOP_KEYS[4:]) if isinstance(doc[key], dict | list) else ("a known key", TOP_KEYS[:4])
        )
        raise ScenarioFileError(file, key, f"{what}, one of {', '.join(valid)}", key)
    base = scenarios.load(top.choice("base", tuple(scenarios.names()))) if "base" in doc else None
    if base is None:
        top.get("tool"), top.get("path")
    if "tool" in doc or base is None:
        tool, diameters = _tool(TomlTable(file, "tool", doc["tool"]))
    else:
        tool, diameters = base.tool, base.tool_diameter
    path = _path(file, doc["path"], folder) if "path" in doc or base is None else base.path
    obstacles = _obstacles(file, doc["obstacle"], folder) if "obstacle" in doc else base.obstacles if base else ()
    if "incision" in doc or base is None:
        incision = _pose(TomlTable(file, "incision", doc.get("incision", {}), ("position_mm", "rpy_deg")))
    else:
        incision = base.incision
    if base is not None and not {"tool", "incision", "start"} & set(doc):
        start = base.start
    else:
        start = _start(file, doc, tool, incision)
    given, weight = _gains(file, doc)
    defaults = base or Scenario(tool=tool, incision=incision, path=path, start=start)
    values = {f: given[f][0] if f in given else getattr(defaults, f) for f in NUMERIC_FIELDS}
    _check_radii(file, values, given)
    try:
        check_relations(values, given)
    except InvalidArgumentError as e:
        field = given[e.argument][1] if e.argument in given else e.argument
        raise ScenarioFileError(file, field, e.expected, e.value) from None
    stem = defaults.name if file.startswith("<") else FilePath(file).stem
    fields: dict[str, Any] = {
        "tool": tool,
        "incision": incision,
        "path": path,
        "start": start,
        "mode": top.choice("mode", ("rcm", "ucm"), defaults.mode),
        "ucm_weight": weight or defaults.ucm_weight,
        "name": top.string("name", stem),
        "description": top.string("description", defaults.description),
        "stack": _stack(TomlTable(file, "stack", doc["stack"])) if "stack" in doc else defaults.stack,
        "obstacles": obstacles,
        "tool_diameter": diameters,
        **values,
    }
    if not obstacles and "stack" not in doc and defaults.stack is CLEARANCE_STACK:
        fields["stack"] = PAPER_STACK  # a base's anatomy removed (obstacle = []): its stack goes with it
    if base is None or set(doc) - {"name", "description", "run", "robot", "base"}:
        fields |= {"paper": None, "variants": {}}
    try:
        sc = dataclasses.replace(defaults, **fields)
    except InvalidArgumentError as e:
        raise ScenarioFileError(file, _field_of(e.argument, doc, given), e.expected, e.value) from None
    run = _run(TomlTable(file, "run", doc.get("run", {}), ("robot", "backend", "solver", "projector")))
    if "robot" in doc:
        if "robot" in doc.get("run", {}):
            raise ScenarioFileError(file, "run.robot", "no robot in [run] beside a [robot] table", doc["run"]["robot"])
        run = dataclasses.replace(run, robot=_robot(TomlTable(file, "robot", doc["robot"]), folder, sc.tool))
    return sc, run


def _field_of(argument: str, doc: dict[str, Any], given: dict[str, tuple[float, str]]) -> str:
    """The file's field for a Scenario argument: a gain's key, ``obstacle[i]`` for ``obstacles[i] ('name')``,
    the ``[tool]`` key of a diameter; else the argument itself (a base's obstacle, say)."""
    if argument in given:
        return given[argument][1]
    obstacle = re.match(r"obstacles\[(\d+)\]", argument)
    if obstacle and "obstacle" in doc:
        return f"obstacle[{obstacle[1]}]"
    if argument.startswith("tool_diameter") and isinstance(doc.get("tool"), dict):
        keys = [k for k in _DIAMETER_KEYS if k in doc["tool"]]
        return f"tool.{keys[0]}" if keys else "tool"
    return argument


_ROBOT_KEYS = ("name", "urdf", "mount_frame", "mount_offset_mm", "mount_rpy_deg", "locked_joints", "package_dirs")
#: from_urdf's arguments -> the [robot] keys they come from (for the errors).
_ROBOT_FIELDS = {
    "path": "urdf",
    "mount_frame": "mount_frame",
    "locked_joints": "locked_joints",
    "mount": "mount_rpy_deg",
    "package_dirs": "package_dirs",
}


def robot_table(data: object, file: str, tool: Tool) -> str | UrdfArm:
    """A ``[robot]`` table read from ``file`` (a relative ``urdf`` is next to it), checked as a scenario
    file's: a robot's name, or a URDF arm loaded once (with ``tool``) to check it.

    Raises:
        ScenarioFileError: naming ``file`` and the table's key.
    """
    return _robot(TomlTable(file, "robot", data), FilePath(file).parent, tool)


def _robot(t: TomlTable, folder: FilePath, tool: Tool) -> str | UrdfArm:
    """The ``[robot]`` table: a robot ``name``, or a URDF arm (built once here, to check it)."""
    t.check(_ROBOT_KEYS)
    if "name" in t.data:
        if len(t.data) > 1:
            raise t.fail(next(k for k in t.data if k != "name"), "nothing beside name (or: urdf, mount_frame, ...)")
        return t.choice("name", ROBOTS)
    urdf = FilePath(t.string("urdf"))
    locked = t.get("locked_joints", [])
    if not (isinstance(locked, list) and all(isinstance(j, str) for j in locked)):
        raise t.fail("locked_joints", "an array of joint names")
    dirs = t.get("package_dirs", [])
    if not (isinstance(dirs, list) and all(isinstance(d, str) for d in dirs)):
        raise t.fail("package_dirs", "an array of directories")
    arm = UrdfArm(
        str(urdf if urdf.is_absolute() else folder / urdf),
        t.string("mount_frame"),
        tuple(t.vector("mount_offset_mm", (0.0, 0.0, 0.0), 1.0)),
        tuple(t.vector("mount_rpy_deg", (0.0, 0.0, 0.0), 1.0)),
        tuple(locked),
        tuple(str(FilePath(d) if FilePath(d).is_absolute() else folder / d) for d in dirs),
    )
    try:
        arm.load(tool)
    except InvalidArgumentError as e:
        raise ScenarioFileError(t.file, t.at(_ROBOT_FIELDS.get(e.argument, "urdf")), e.expected, e.value) from None
    return arm


def _run(t: TomlTable) -> RunOptions:
    robot = t.choice("robot", ("none", *ROBOTS), "none")
    backend = t.choice("backend", BACKENDS, "projection")
    solver = t.choice("solver", solver_names()) if "solver" in t.data else None  # also qpsolvers:NAME installed
    projector = t.choice("projector", PROJECTORS, "exact")
    if solver is not None and backend != "hqp":
        raise t.fail("solver", "no solver unless backend = 'hqp'")
    if backend == "hqp" and projector != "exact":
        raise t.fail("projector", "'exact' with backend = 'hqp'")
    return RunOptions(None if robot == "none" else robot, backend, solver, projector)


def loads_with_run(source_text: str, source: str = "<string>") -> tuple[Scenario, RunOptions]:
    """Parse a TOML scenario; relative CSV files are found next to ``source`` (else the cwd)."""
    doc = parse_toml(source_text, source)
    folder = FilePath(source).parent if not source.startswith("<") else FilePath.cwd()
    try:
        return scenario_of(source, doc, folder)
    except RUNAWAY as e:  # a table's blame() names the table; this is the last net
        raise ScenarioFileError(source, "file", "values small enough to compute with", type(e).__name__) from None


def loads(source_text: str, source: str = "<string>") -> Scenario:
    """A :class:`~qpucm.Scenario` from TOML text; ``source`` names it in error messages."""
    return loads_with_run(source_text, source)[0]


def load_file_with_run(path: str | os.PathLike[str]) -> tuple[Scenario, RunOptions]:
    """A scenario file's :class:`~qpucm.Scenario` and its ``[run]`` options."""
    return loads_with_run(read_text(path), os.fspath(path))


def load_file(path: str | os.PathLike[str]) -> Scenario:
    """The :class:`~qpucm.Scenario` of a TOML scenario file (see the module docstring)."""
    return load_file_with_run(path)[0]


def load_any(name_or_file: str, overrides: dict[str, float] | None = None) -> tuple[Scenario, RunOptions]:
    """A built-in scenario by name, or a scenario file (``.toml``), with fields overridden.

    Returns the scenario and the file's ``[run]`` defaults (the plain defaults for a built-in).
    """
    overrides = overrides or {}
    if name_or_file.endswith(".toml") or pathlib.Path(name_or_file).is_file():
        sc, run = load_file_with_run(name_or_file)
        return (sc.replace(**overrides) if overrides else sc), run
    return scenarios.load(name_or_file, **overrides), RunOptions()
