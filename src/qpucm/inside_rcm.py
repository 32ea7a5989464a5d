"""The inside phase of the RCM mode in one compiled call: the controller's fast path.

Inside the incision in RCM mode the stack is fixed: the alignment, the path
following and, on a robot, ``no_spin``. :class:`InsideRCM` evaluates the incision
geometry, the three records, their chaining with the robot's frame Jacobian and the
projection hierarchy (the velocity, or only the level dampings the ``hqp`` backend
reads) in one kernel, :func:`_inside_rcm`, which calls the compiled functions the task
objects use (:func:`~qpucm.geometry.incision._incision_numbers`,
:func:`~qpucm.tasks.path_following._path_following_step`,
:func:`~qpucm.tasks.rcm._reduced_record`, :func:`~qpucm.hierarchy.projection._hierarchy_kernel`).

One call instead of about twenty through Python is most of a control step's cost at
these sizes (see ``benchmarks/``). The results are the task objects' (to round-off:
a few products are summed in another order), which ``tests/test_inside_rcm.py`` checks
over whole runs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._jit import kernel
from .geometry.curved_tool import CurvedTool
from .geometry.incision import COINCIDENT, MIN_DENOMINATOR, _incision_numbers, geometry_status
from .geometry.straight_tool import StraightTool
from .hierarchy.hqp import SCALE_SPREAD, _column_scale_kernel
from .hierarchy.linalg import Damping, matmul, matvec
from .hierarchy.projection import LevelReport, _hierarchy_kernel
from .hierarchy.qp_daqp import Stack, _assemble
from .tasks import PathFollowingTask, RCMTask, TaskRecord
from .tasks.path_following import _path_following_step
from .tasks.rcm import _reduced_record
from .tasks.task import Array

#: Task names of the inside RCM stack, without and with a robot.
STACK = ("rcm", "path_following")
STACK_ROBOT = ("rcm", "path_following", "no_spin")


class InsideStep(NamedTuple):
    """One inside-phase evaluation, as arrays (records are built only if asked for). ``J``,
    ``target``, ``error`` and ``info`` are buffers the next evaluation overwrites.

    Attributes:
        J, target, error: the rows of the alignment [0:m], the path following [2:5] and ``no_spin``
            [5:8] (chained with the robot's Jacobian on a robot; ``error`` has the first two).
        m: the alignment's row count (2, or 0 when the incision is at ``O_e``).
        info: ``(rank, sigma_min, damping, adaptive)`` per level, from the projection hierarchy.
        velocity: its velocity (n,) (zeros if only the reports were asked for).
        stack: the DAQP problem of the ``hqp`` backend when one solve holds it (see
            :class:`~qpucm.hierarchy.qp_daqp.DirectSolve`), else None.
        rcm_status: the alignment's status (the incision geometry's).
        angle: RCM angle [rad]; d_norm: ``||d_rcm||`` [m]; d_pf: ``||d_pf||`` [m].
        at_end: the path's end was reached (the phase is then "done").
        damped: the hierarchy's adaptive damping was switched on at a level.
        s: the progress along the path [m].
    """

    J: Array
    target: Array
    error: Array
    m: int
    info: Array
    velocity: Array
    stack: Stack | None
    rcm_status: str
    angle: float
    d_norm: float
    d_pf: float
    at_end: bool
    damped: bool
    s: float

    def records(self) -> list[TaskRecord]:
        """The stack's task records."""
        J, t, e, m = self.J, self.target, self.error, self.m
        records = [
            TaskRecord("rcm", e[:m], J[:m], t[:m], status=self.rcm_status),
            TaskRecord("path_following", e[2:5], J[2:5], t[2:5], status="end of path" if self.at_end else "ok"),
        ]
        if self.info.shape[0] == 3:
            records.append(TaskRecord("no_spin", np.zeros(3), J[5:8], t[5:8]))
        return records

    def reports(self) -> tuple[LevelReport, ...]:
        """The projection hierarchy's report of each level."""
        return tuple(
            LevelReport(name, int(rank), sigma, mu, adaptive > 0.0)
            for name, (rank, sigma, mu, adaptive) in zip(STACK_ROBOT, self.info.tolist(), strict=False)
        )


class InsideRCM:
    """The compiled inside-phase RCM evaluation of ``rcm`` and ``path_following``.

    Args:
        rcm, path_following: the controller's tasks (their tool, incision, path and tracker).
        damping: the projection hierarchy's damping settings.
        projector: "exact" or "paper".
    """

    def __init__(self, rcm: RCMTask, path_following: PathFollowingTask, damping: Damping, projector: str) -> None:
        if not supports(rcm):
            raise ValueError("InsideRCM needs a StraightTool or a CurvedTool")
        self.tracker = path_following.tracker
        pf, path = path_following, path_following.path
        radius = rcm.tool.radius if isinstance(rcm.tool, CurvedTool) else 0.0
        self._constants = (
            np.array(rcm.incision.translation, dtype=float), radius, rcm.lam,
            pf._tip.rRo, np.array(pf.incision.translation, dtype=float), pf._tip.tip,
            path._points, path._dirs, path._lens, path._arc, self.tracker.window, pf.v_tis, pf.beta,
        )  # fmt: skip
        self._damping = (projector == "exact", damping.rcond, damping.atol, damping.threshold, damping.max_damping)
        self._numbers = np.zeros(9)
        self._pf = np.zeros(30)
        self._buffers: dict[int, tuple[Array, Array, Array, Array]] = {}
        self._no_robot = np.zeros((0, 6))

    def evaluate(
        self, R: Array, p: Array, J_e: Array | None, velocity: bool, hard: tuple[Array, ...] | None
    ) -> InsideStep:
        """The inside step at the pose ``(R, p)`` of R_e (``J_e``: the robot's 6 x n frame Jacobian in
        R_e, None without a robot); advances the path tracker. ``velocity=False``: the reports only;
        ``hard`` (``lower, upper, G, g_lower, g_upper``, see :func:`~qpucm.hierarchy.backend.explicit_bounds`):
        also the ``hqp`` backend's DAQP stack."""
        robot = J_e is not None
        n = 6 if J_e is None else J_e.shape[1]
        buffers = self._buffers.get(n)
        if buffers is None:  # rows not written by the kernel stay zero (no_spin's target)
            buffers = self._buffers[n] = (np.zeros((8, n)), np.zeros(8), np.zeros(5), np.zeros((2 + robot, 4)))
        J, t, e, info = buffers
        v = np.zeros(n)
        build = hard is not None
        lower, upper, G, g_lower, g_upper = hard if hard is not None else _NO_HARD
        m, A, bu, bl, breaks, S = _inside_rcm(
            R, p, *self._constants, self.tracker._progress, self.tracker._cursor,
            self._no_robot if J_e is None else J_e, robot, velocity, *self._damping,
            build, lower, upper, G, g_lower, g_upper, SCALE_SPREAD, J, t, e, v, info, self._numbers, self._pf,
        )  # fmt: skip
        r_norm, s_tool, den, angle, d_norm, d_pf, at_end, damped, s_path = self._numbers.tolist()
        stack = Stack(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist()))) if A.shape[0] else None
        status = geometry_status(r_norm, s_tool, den)
        return InsideStep(J, t, e, m, info, v, stack, status, angle, d_norm, d_pf, at_end > 0.0, damped > 0.0, s_path)


def supports(rcm: RCMTask) -> bool:
    """Whether :class:`InsideRCM` handles this task's tool (the two built-in ones)."""
    return type(rcm.tool) in (StraightTool, CurvedTool)


_NO_HARD = (np.zeros(0), np.zeros(0), np.zeros((0, 0)), np.zeros(0), np.zeros(0))


@kernel
def _inside_rcm(
    R: Array,
    p: Array,
    incision: Array,
    radius: float,
    lam: float,
    rRo: Array,
    r_p: Array,
    tip: Array,
    pts: Array,
    dirs: Array,
    lens: Array,
    arc: Array,
    window: float,
    v_tis: float,
    beta: float,
    progress: Array,
    cursor: NDArray[np.int64],
    J_e: Array,
    robot: bool,
    velocity: bool,
    exact: bool,
    rcond: float,
    atol: float,
    threshold: float,
    max_damping: float,
    build: bool,
    lower: Array,
    upper: Array,
    G: Array,
    g_lower: Array,
    g_upper: Array,
    spread: float,
    J: Array,
    t: Array,
    e: Array,
    v: Array,
    info: Array,
    numbers: Array,
    pf: Array,
) -> tuple[int, Array, Array, Array, NDArray[np.int32], Array]:
    """:meth:`InsideRCM.evaluate` compiled: ``(m, A, bupper, blower, break_points, S)``, ``m`` the
    alignment's row count (2, or 0 when the incision is at ``O_e``), then the DAQP stack of
    :meth:`~qpucm.hierarchy.qp_daqp.Stack.build` if ``build`` and one solve holds the problem
    (every level has rows; no level but the last damped), else an ``A`` without rows.

    Writes the rows ``J`` / targets ``t`` of the alignment [0:m], path following [2:5] and
    ``no_spin`` [5:8] (with a robot, chained: ``J J_e``), the errors ``e`` of the first two,
    the velocity ``v`` (if ``velocity``) and ``info`` of ``_hierarchy_kernel``, the geometry's
    ``(||V_er||, s on the tool, 1 - d . kappa, angle, ||d_rcm||)``, ``||d_pf||``, at the end (1/0),
    damped (1/0) and the path's progress to ``numbers``, and the path task's buffer to ``pf``.
    """
    r = matvec(R.T, incision - p)  # the incision in R_e
    if radius > 0.0:  # CurvedTool.project
        a = math.atan2(r[1], -(r[0] - radius))
        c, sn = math.cos(a), math.sin(a)
        point = np.array([radius * (1.0 - c), radius * sn, 0.0])
        tangent = np.array([sn, c, 0.0])
        curvature = np.array([c / radius, -sn / radius, 0.0])
        s = radius * a
    else:  # StraightTool.project
        s = r[1]
        point = np.array([0.0, s, 0.0])
        tangent = np.array([0.0, 1.0, 0.0])
        curvature = np.zeros(3)
    geo = np.empty(14)
    _incision_numbers(r, point, tangent, curvature, geo)
    r_norm, den = geo[9], geo[12]
    numbers[0], numbers[1], numbers[2], numbers[3], numbers[4] = r_norm, s, den, geo[13], geo[10]
    m = 0
    if r_norm >= COINCIDENT:
        rows, e2 = _reduced_record(
            geo[0:3].copy(), geo[6:9].copy(), r, tangent, curvature, r_norm, geo[11], max(den, MIN_DENOMINATOR)
        )
        m = 2
        e[0:2] = e2
        t[0:2] = -lam * e2
        J[0:2] = matmul(rows, J_e) if robot else rows
    _path_following_step(R, p, rRo, r_p, tip, pts, dirs, lens, arc, window, progress, cursor, v_tis, beta, pf)
    e[2:5] = pf[0:3]
    t[2:5] = pf[3:6]
    J_pf = pf[6:24].copy().reshape((3, 6))
    J[2:5] = matmul(J_pf, J_e) if robot else J_pf
    numbers[5] = np.sqrt(np.dot(pf[0:3], pf[0:3]))  # ||d_pf||
    numbers[6] = pf[26]  # at the end
    numbers[8] = pf[24]  # the progress along the path
    none = np.zeros((0, v.shape[0]))
    if robot:
        J[5:8] = J_e[3:6]
        Js = (J[0:m].copy(), J[2:5].copy(), J[5:8].copy())
        ts = (t[0:m].copy(), t[2:5].copy(), np.zeros(3))
        _hierarchy_kernel(Js, ts, (0.0, 0.0, 0.0), exact, velocity, rcond, atol, threshold, max_damping, v, info)
        numbers[7] = info[:, 3].max()  # a level was damped
        if build and m > 0 and info[0, 2] == 0.0 and info[1, 2] == 0.0:
            return (m, *_stack(Js, ts, info[:, 2].copy(), lower, upper, G, g_lower, g_upper, spread))
    else:
        Js2 = (J[0:m].copy(), J[2:5].copy())
        ts2 = (t[0:m].copy(), t[2:5].copy())
        _hierarchy_kernel(Js2, ts2, (0.0, 0.0), exact, velocity, rcond, atol, threshold, max_damping, v, info)
        numbers[7] = info[:, 3].max()
        if build and m > 0 and info[0, 2] == 0.0:
            return (m, *_stack(Js2, ts2, info[:, 2].copy(), lower, upper, G, g_lower, g_upper, spread))
    return m, none, np.zeros(0), np.zeros(0), np.zeros(0, np.int32), np.ones(v.shape[0])


@kernel
def _stack(
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    dampings: Array,
    lower: Array,
    upper: Array,
    G: Array,
    g_lower: Array,
    g_upper: Array,
    spread: float,
) -> tuple[Array, Array, Array, NDArray[np.int32], Array]:
    """The single-solve DAQP stack of :class:`~qpucm.hierarchy.qp_daqp.DirectSolve` for the levels
    ``Js`` (weight 1, these dampings), with its column scale ``S``: ``(A, bupper, blower, breaks, S)``."""
    n = Js[0].shape[1]
    S = _column_scale_kernel(Js, spread)
    A, bu, bl, breaks = _assemble(
        G, g_upper, g_lower, np.zeros((0, n)), np.zeros(0), Js, ts, np.ones(len(Js)), dampings,
        len(Js), lower, upper, S, not dampings[-1] > 0.0,
    )  # fmt: skip
    return A, bu, bl, breaks, S
