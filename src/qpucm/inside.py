"""The inside phase in one or two compiled calls: the controller's fast path.

Inside the incision in RCM mode the stack is fixed: the alignment, the path
following and, on a robot, ``no_spin``. :class:`InsideRCM` evaluates the incision
geometry, the three records, their chaining with the robot's frame Jacobian and the
projection hierarchy (the velocity, or only the level dampings the ``hqp`` backend
reads, and then the DAQP problem) in one kernel, :func:`_inside_rcm`. In UCM mode the
stack depends on the region (and may be solved twice when the wall is ahead):
:class:`InsideUCM` computes the records in one call (:func:`_inside_records`) and each
stack's hierarchy in another. The kernels call the compiled functions the task objects
use (:func:`~qpucm.geometry.incision._incision_numbers`,
:func:`~qpucm.tasks.path_following._path_following_step`,
:func:`~qpucm.tasks.rcm._reduced_record`, :func:`~qpucm.hierarchy.projection._hierarchy_kernel`).

One or two calls instead of about twenty through Python are most of a control step's
cost at these sizes (see ``benchmarks/``). The results are the task objects' (to
round-off: a few products are summed in another order), which ``tests/test_inside.py``
checks over whole runs. Tools other than the two built-in ones take the general path.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._jit import kernel
from .geometry.curved_tool import CurvedTool, arc_projection
from .geometry.incision import COINCIDENT, MIN_DENOMINATOR, _incision_numbers, geometry_status
from .geometry.straight_tool import StraightTool, line_projection
from .hierarchy.hqp import SCALE_SPREAD, ExplicitBounds, _column_scale_kernel
from .hierarchy.linalg import Damping, matmul, matvec
from .hierarchy.projection import MIN_WEIGHT, LevelReport, _hierarchy_kernel
from .hierarchy.qp_daqp import DaqpProblem as Stack
from .hierarchy.qp_daqp import _assemble
from .tasks import Bounds, PathFollowingTask, RCMTask, TaskRecord, UCMTask
from .tasks.path_following import _path_following_step
from .tasks.rcm import _reduced_record
from .tasks.task import Array

#: Task names of the inside RCM stack with a robot (without one: the first two).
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

    @property
    def names(self) -> tuple[str, ...]:
        """The levels' names."""
        return STACK_ROBOT[: self.info.shape[0]]

    def records(self) -> list[TaskRecord]:
        """The stack's task records."""
        return _task_records(self.names, self.J, self.target, self.error, self.m, self.rcm_status, self.at_end)

    def reports(self) -> tuple[LevelReport, ...]:
        """The projection hierarchy's report of each level."""
        return reports(self.names, self.info)


class InsidePhase:
    """What both modes' compiled inside phase keep: the tasks' constants and the buffers.

    Args:
        rcm: the controller's alignment task (RCM or UCM: its tool, incision and gain).
        path_following: the controller's path task (its path and tracker).
        damping: the projection hierarchy's damping settings.
        projector: "exact" or "paper".
    """

    def __init__(self, rcm: RCMTask, path_following: PathFollowingTask, damping: Damping, projector: str) -> None:
        if not supports(rcm):
            raise ValueError(f"{type(self).__name__} needs a StraightTool or a CurvedTool")
        self.tracker = path_following.tracker
        pf, path = path_following, path_following.path
        radius = rcm.tool.radius if isinstance(rcm.tool, CurvedTool) else 0.0
        #: what the kernels read of the tasks: the incision in the world, the tool's radius (0: straight),
        #: lambda; the path task's incision frame, tip, path arrays, window, tissue speed and return gain
        self._constants = (
            np.array(rcm.incision.translation, dtype=float), radius, rcm.lam,
            pf._tip.rRo, np.array(pf.incision.translation, dtype=float), pf._tip.tip,
            path._points, path._dirs, path._lens, path._arc, self.tracker.window, pf.v_tis, pf.beta,
        )  # fmt: skip
        self._damping = (projector == "exact", damping.rcond, damping.atol, damping.threshold, damping.max_damping)
        self._numbers = np.zeros(9)
        self._pf = np.zeros(30)
        self._buffers: dict[int, ExplicitBounds] = {}
        self._no_robot = np.zeros((0, 6))

    def _buffers_for(self, n: int, levels: int) -> ExplicitBounds:
        """``(J, t, e, info, wall)`` for ``n`` variables; rows the kernels do not write stay zero
        (``no_spin``'s target)."""
        buffers = self._buffers.get(n)
        if buffers is None:
            buffers = self._buffers[n] = (
                np.zeros((8, n)),
                np.zeros(8),
                np.zeros(5),
                np.zeros((levels, 4)),
                np.zeros(n),
            )
        return buffers


class InsideRCM(InsidePhase):
    """The compiled inside phase of the RCM mode: one call for the step (:meth:`evaluate`)."""

    def evaluate(
        self, R: Array, p: Array, J_e: Array | None, velocity: bool, hard: ExplicitBounds | None
    ) -> InsideStep:
        """The inside step at the pose ``(R, p)`` of R_e (``J_e``: the robot's 6 x n frame Jacobian in
        R_e, None without a robot); advances the path tracker. ``velocity=False``: the reports only;
        ``hard`` (``lower, upper, G, g_lower, g_upper``, see :func:`~qpucm.hierarchy.backend.explicit_bounds`):
        also the ``hqp`` backend's DAQP stack."""
        robot = J_e is not None
        n = 6 if J_e is None else J_e.shape[1]
        J, t, e, info, wall = self._buffers_for(n, 3 if robot else 2)
        v = np.zeros(n)
        m, A, bu, bl, breaks, S = _inside_rcm(
            R, p, self._constants, self.tracker._progress, self.tracker._cursor,
            self._no_robot if J_e is None else J_e, robot, velocity, self._damping,
            hard is not None, _NO_HARD if hard is None else hard, SCALE_SPREAD, J, t, e, wall, v, info,
            self._numbers, self._pf,
        )  # fmt: skip
        r_norm, s_tool, den, angle, d_norm, d_pf, at_end, damped, s_path = self._numbers.tolist()
        stack = Stack(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist()))) if A.shape[0] else None
        status = geometry_status(r_norm, s_tool, den)
        return InsideStep(J, t, e, m, info, v, stack, status, angle, d_norm, d_pf, at_end > 0.0, damped > 0.0, s_path)


class UCMRecords(NamedTuple):
    """The inside-phase records of the UCM mode, as arrays (buffers the next evaluation overwrites).

    Attributes:
        J, target, error, m: as :class:`InsideStep` (the alignment rows serve the ``rcm`` and the
            weighted ``ucm`` levels).
        wall: the wall row ``d/dt ||d_rcm|| = wall @ v`` (n,).
        alpha: the UCM weight ``alpha_obs(||d_rcm||)``.
        status: the incision geometry's status.
        angle, d_norm, d_pf, at_end, s: as :class:`InsideStep`.
    """

    J: Array
    target: Array
    error: Array
    m: int
    wall: Array
    alpha: float
    status: str
    angle: float
    d_norm: float
    d_pf: float
    at_end: bool
    s: float

    def records(self, stack: tuple[str, ...], damping: float, bound: float) -> list[TaskRecord]:
        """The task records of ``stack``, as the tasks give them (``damping``: the UCM level's,
        ``bound``: the wall's upper bound on ``wall @ v``)."""
        wall = Bounds(self.wall[None, :].copy(), np.array([-np.inf]), np.array([bound]))
        return _task_records(
            stack, self.J, self.target, self.error, self.m, self.status, self.at_end, (damping, self.alpha, wall)
        )


def _task_records(
    names: tuple[str, ...],
    J: Array,
    t: Array,
    e: Array,
    m: int,
    status: str,
    at_end: bool,
    ucm: tuple[float, float, Bounds] | None = None,
) -> list[TaskRecord]:
    """The task records ``names`` from the kernels' rows (see :class:`InsideStep`): the alignment's
    status is the geometry's; ``ucm``: the UCM level's ``(damping, weight, wall bounds)``."""
    made = {
        "rcm": lambda: TaskRecord("rcm", e[:m], J[:m], t[:m], status=status),
        "path_following": lambda: TaskRecord(
            "path_following", e[2:5], J[2:5], t[2:5], status="end of path" if at_end else "ok"
        ),
        "no_spin": lambda: TaskRecord("no_spin", np.zeros(3), J[5:8], t[5:8]),
    }
    if ucm is not None:
        damping, weight, wall = ucm
        made["ucm"] = lambda: TaskRecord("ucm", e[:m], J[:m], t[:m], damping, weight, wall, status)
    return [made[name]() for name in names]


def reports(names: tuple[str, ...], info: Array) -> tuple[LevelReport, ...]:
    """The :class:`LevelReport` of each level from ``_hierarchy_kernel``'s ``info``."""
    return tuple(
        LevelReport(name, int(rank), sigma, mu, adaptive > 0.0)
        for name, (rank, sigma, mu, adaptive) in zip(names, info.tolist(), strict=True)
    )


class InsideUCM(InsidePhase):
    """The compiled inside phase of the UCM mode: the records in one call (:meth:`records`), then
    the hierarchy of the region's stack in another (:meth:`hierarchy`; :meth:`stack` for DAQP), as
    often as the controller asks (a second time when the wall is ahead).

    Args:
        ucm, path_following: the controller's tasks.
        damping, projector: as :class:`InsidePhase`.
    """

    def __init__(self, ucm: UCMTask, path_following: PathFollowingTask, damping: Damping, projector: str) -> None:
        super().__init__(ucm, path_following, damping, projector)
        self.ucm = ucm

    def records(self, R: Array, p: Array, J_e: Array | None) -> UCMRecords:
        """The records at the pose ``(R, p)`` of R_e (``J_e`` as :meth:`InsideRCM.evaluate`);
        advances the path tracker."""
        robot = J_e is not None
        n = 6 if J_e is None else J_e.shape[1]
        J, t, e, _, wall = self._buffers_for(n, 3 if robot else 2)
        m = _inside_records(
            R, p, self._constants, self.tracker._progress, self.tracker._cursor,
            self._no_robot if J_e is None else J_e, robot, J, t, e, wall, self._numbers, self._pf,
        )  # fmt: skip
        r_norm, s_tool, den, angle, d_norm, d_pf, at_end, _, s_path = self._numbers.tolist()
        status = geometry_status(r_norm, s_tool, den)
        return UCMRecords(J, t, e, m, wall, self.ucm.weight(d_norm), status, angle, d_norm, d_pf, at_end > 0.0, s_path)

    def levels(self, rec: UCMRecords, stack: tuple[str, ...]) -> list[tuple[Array, Array, float, float]]:
        """``(J, target, weight, damping)`` of each level of ``stack`` (names as
        :func:`~qpucm.hierarchy.task_stack`, and ``no_spin``), as their task records have them."""
        J, t, m = rec.J, rec.target, rec.m
        rows = {
            "rcm": (J[0:m], t[0:m], 1.0, 0.0),
            "ucm": (J[0:m], t[0:m], rec.alpha, self.ucm.damping),
            "path_following": (J[2:5], t[2:5], 1.0, 0.0),
            "no_spin": (J[5:8], t[5:8], 1.0, 0.0),
        }
        return [rows[name] for name in stack]

    def hierarchy(
        self, levels: list[tuple[Array, Array, float, float]], n: int, velocity: bool
    ) -> tuple[Array, Array, bool]:
        """The projection hierarchy of ``levels``: ``(v, info)`` as ``_hierarchy_kernel`` gives them
        (``v`` zero if not ``velocity``), and whether a level was damped."""
        v, info = np.zeros(n), np.zeros((len(levels), 4))
        fixed = tuple(mu / w if w >= MIN_WEIGHT else -1.0 for _, _, w, mu in levels)  # -1: skipped
        _hierarchy_kernel(  # the rows are contiguous slices of the record buffers
            tuple(J for J, _, _, _ in levels), tuple(t for _, t, _, _ in levels),
            fixed, self._damping[0], velocity, *self._damping[1:], v, info,
        )  # fmt: skip
        return v, info, any(row[3] > 0.0 for row in info.tolist())

    @staticmethod
    def taking_part(
        levels: list[tuple[Array, Array, float, float]], info: Array
    ) -> list[tuple[Array, Array, float, float]]:
        """The levels that take part in the ``hqp`` backend's problem (weight, rows), each with the
        damping it gets there (its weight times the hierarchy's damping in ``info``)."""
        return [
            (J, t, w, w * mu)
            for (J, t, w, _), mu in zip(levels, info[:, 2].tolist(), strict=True)
            if w >= MIN_WEIGHT and J.shape[0]
        ]

    @staticmethod
    def stack(taking: list[tuple[Array, Array, float, float]], hard: ExplicitBounds) -> Stack | None:
        """The single-solve DAQP stack of the levels ``taking`` part (:meth:`taking_part`), or None
        if one solve does not hold them (a damped level above another)."""
        if not taking or any(mu > 0.0 for _, _, _, mu in taking[:-1]):
            return None
        A, bu, bl, breaks, S = _stack(
            tuple(J for J, _, _, _ in taking), tuple(t for _, t, _, _ in taking),
            np.array([w for _, _, w, _ in taking]), np.array([mu for _, _, _, mu in taking]),
            *hard, SCALE_SPREAD,
        )  # fmt: skip
        return Stack(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist())))


def supports(rcm: RCMTask) -> bool:
    """Whether the compiled inside phase handles this task's tool (the two built-in ones)."""
    return type(rcm.tool) in (StraightTool, CurvedTool)


_NO_HARD: ExplicitBounds = (np.zeros(0), np.zeros(0), np.zeros((0, 0)), np.zeros(0), np.zeros(0))


@kernel
def _inside_records(
    R: Array,
    p: Array,
    constants: tuple[Any, ...],
    progress: Array,
    cursor: NDArray[np.int64],
    J_e: Array,
    robot: bool,
    J: Array,
    t: Array,
    e: Array,
    wall: Array,
    numbers: Array,
    pf: Array,
) -> int:
    """The records of the inside phase at the pose ``(R, p)``; returns the alignment's row count
    (2, or 0 when the incision is at ``O_e``).

    Writes the rows ``J`` / targets ``t`` of the alignment [0:m], path following [2:5] and
    ``no_spin`` [5:8] (with a robot, chained: ``J J_e``), the errors ``e`` of the first two, the
    UCM wall row ``d/dt ||d_rcm||`` (chained) to ``wall``, the geometry's ``(||V_er||, s on the
    tool, 1 - d . kappa, angle, ||d_rcm||)``, ``||d_pf||``, at the end (1/0) and the path's
    progress to ``numbers`` [0:7] and [8], and the path task's buffer to ``pf``. ``constants``: see
    :attr:`InsidePhase._constants`; ``progress``, ``cursor``: the path tracker's state.
    """
    incision, radius, lam, rRo, r_p, tip, pts, dirs, lens, arc, window, v_tis, beta = constants
    r = matvec(R.T, incision - p)  # the incision in R_e
    if radius > 0.0:
        s, point, tangent, curvature = arc_projection(r, radius)
    else:
        s, point, tangent, curvature = line_projection(r)
    geo = np.empty(14)
    _incision_numbers(r, point, tangent, curvature, geo)
    r_norm, den, d_norm = geo[9], geo[12], geo[10]
    numbers[0], numbers[1], numbers[2], numbers[3], numbers[4] = r_norm, s, den, geo[13], d_norm
    m = 0
    if r_norm >= COINCIDENT:
        rows, e2 = _reduced_record(
            geo[0:3].copy(), geo[6:9].copy(), r, tangent, curvature, r_norm, geo[11], max(den, MIN_DENOMINATOR)
        )
        m = 2
        e[0:2] = e2
        t[0:2] = -lam * e2
        J[0:2] = matmul(rows, J_e) if robot else rows
    row = np.zeros((1, 6))  # UCMTask._distance_row: n^T A, n = d_rcm / ||d_rcm||, A = (-I, [V_er]x)
    if d_norm >= COINCIDENT:
        nd = geo[3:6] / d_norm
        row[0, 0:3] = -nd
        row[0, 3], row[0, 4], row[0, 5] = (
            nd[1] * r[2] - nd[2] * r[1], nd[2] * r[0] - nd[0] * r[2], nd[0] * r[1] - nd[1] * r[0]
        )  # fmt: skip
    wall[:] = matmul(row, J_e)[0] if robot else row[0]
    _path_following_step(R, p, rRo, r_p, tip, pts, dirs, lens, arc, window, progress, cursor, v_tis, beta, pf)
    e[2:5] = pf[0:3]
    t[2:5] = pf[3:6]
    J_pf = pf[6:24].copy().reshape((3, 6))
    J[2:5] = matmul(J_pf, J_e) if robot else J_pf
    if robot:
        J[5:8] = J_e[3:6]
    numbers[5] = np.sqrt(np.dot(pf[0:3], pf[0:3]))  # ||d_pf||
    numbers[6] = pf[26]  # at the end
    numbers[8] = pf[24]  # the progress along the path
    return m


@kernel
def _inside_rcm(
    R: Array,
    p: Array,
    constants: tuple[Any, ...],
    progress: Array,
    cursor: NDArray[np.int64],
    J_e: Array,
    robot: bool,
    velocity: bool,
    damping: tuple[bool, float, float, float, float],
    build: bool,
    hard: ExplicitBounds,
    spread: float,
    J: Array,
    t: Array,
    e: Array,
    wall: Array,
    v: Array,
    info: Array,
    numbers: Array,
    pf: Array,
) -> tuple[int, Array, Array, Array, NDArray[np.int32], Array]:
    """:meth:`InsideRCM.evaluate` compiled: :func:`_inside_records`, then the hierarchy of the RCM
    stack: ``(m, A, bupper, blower, break_points, S)``, ``m`` the alignment's row count, then the
    DAQP stack of :meth:`~qpucm.hierarchy.qp_daqp.Stack.build` if ``build`` and one solve holds
    the problem (every level has rows; no level but the last damped), else an ``A`` without rows.

    Also writes the velocity ``v`` (if ``velocity``) and ``info`` of ``_hierarchy_kernel``, and
    damped (1/0) to ``numbers[7]``. ``damping``: ``(exact, rcond, atol, threshold, max_damping)``;
    ``hard``: ``(lower, upper, G, g_lower, g_upper)``.
    """
    m = _inside_records(R, p, constants, progress, cursor, J_e, robot, J, t, e, wall, numbers, pf)
    exact, rcond, atol, threshold, max_damping = damping
    lower, upper, G, g_lower, g_upper = hard
    none = np.zeros((0, v.shape[0]))
    if robot:
        Js = (J[0:m].copy(), J[2:5].copy(), J[5:8].copy())
        ts = (t[0:m].copy(), t[2:5].copy(), np.zeros(3))
        _hierarchy_kernel(Js, ts, (0.0, 0.0, 0.0), exact, velocity, rcond, atol, threshold, max_damping, v, info)
        numbers[7] = info[:, 3].max()  # a level was damped
        if build and m > 0 and info[0, 2] == 0.0 and info[1, 2] == 0.0:
            return (m, *_stack(Js, ts, np.ones(3), info[:, 2].copy(), lower, upper, G, g_lower, g_upper, spread))
    else:
        Js2 = (J[0:m].copy(), J[2:5].copy())
        ts2 = (t[0:m].copy(), t[2:5].copy())
        _hierarchy_kernel(Js2, ts2, (0.0, 0.0), exact, velocity, rcond, atol, threshold, max_damping, v, info)
        numbers[7] = info[:, 3].max()
        if build and m > 0 and info[0, 2] == 0.0:
            return (m, *_stack(Js2, ts2, np.ones(2), info[:, 2].copy(), lower, upper, G, g_lower, g_upper, spread))
    return m, none, np.zeros(0), np.zeros(0), np.zeros(0, np.int32), np.ones(v.shape[0])


@kernel
def _stack(
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    weights: Array,
    dampings: Array,
    lower: Array,
    upper: Array,
    G: Array,
    g_lower: Array,
    g_upper: Array,
    spread: float,
) -> tuple[Array, Array, Array, NDArray[np.int32], Array]:
    """The single-solve DAQP stack of :class:`~qpucm.hierarchy.qp_daqp.DirectSolve` for the levels
    ``Js`` (all taking part) with their weights and dampings, and its column scale ``S``:
    ``(A, bupper, blower, breaks, S)``."""
    n = Js[0].shape[1]
    S = _column_scale_kernel(Js, spread)
    A, bu, bl, breaks = _assemble(
        G, g_upper, g_lower, np.zeros((0, n)), np.zeros(0), Js, ts, weights, dampings,
        len(Js), lower, upper, S, not dampings[-1] > 0.0,
    )  # fmt: skip
    return A, bu, bl, breaks, S
