"""The alignment (RCM and UCM) and path-following tasks as Pink tasks, on a frame of any Pink model.

Each task evaluates this project's task of the same name (:mod:`qpucm.tasks`) at the pose and LOCAL
Jacobian of the frame R_e that carries the tool: the twist rows (over the twist of R_e in R_e, as
qpucm writes them) are chained with that Jacobian (:func:`qpucm.kinematics.chained`), so that the
rows are over Pink's tangent space. Pink's convention holds: ``solve_ik`` asks
``J(q) dq = -gain e(q)`` with ``J = de/dq``; ``gain`` is Pink's (dimensionless, in [0, 1]): qpucm's
rate gain ``lam`` [1/s] at period ``dt`` is ``gain = lam dt``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from pink import Configuration
from pink.exceptions import TargetNotSet
from pink.tasks import Task

from .. import tasks as qt
from .._array import Array
from .._validate import negative, positive, vector
from ..errors import InvalidArgumentError
from ..geometry.tool import Tool
from ..kinematics import Kinematics, chained
from ..paths import Path
from ..tasks.ucm_weight import WeightKind


def frame_kinematics(configuration: Configuration, frame: str) -> Kinematics:
    """What a qpucm task reads at ``configuration``: the pose of ``frame`` (R_e) in the world, ``q``
    and the frame's LOCAL Jacobian (6, nv), whose product with ``dq`` is the twist of R_e in R_e."""
    oMe = configuration.get_transform_frame_to_world(frame)
    return Kinematics(oMe, configuration.q, configuration.get_frame_jacobian(frame))


class FrameReader:
    """:func:`frame_kinematics` of ``frame``, read once per configuration.

    The same :class:`~qpucm.Kinematics` object is returned while the configuration and its ``q``
    are the same objects (Pink replaces ``q``, a read-only copy, at each ``update``), so that a
    task's :meth:`compute_error` and :meth:`compute_jacobian` share one incision evaluation (the
    qpucm tasks cache their evaluation by the identity of the ``Kinematics``)."""

    def __init__(self, frame: str) -> None:
        if not isinstance(frame, str) or not frame:
            raise InvalidArgumentError("frame", "the name of the frame R_e that carries the tool", frame)
        self.frame = frame
        self._key: tuple[Configuration, Array] | None = None
        self._k: Kinematics | None = None

    def __call__(self, configuration: Configuration) -> Kinematics:
        key = self._key
        if self._k is None or key is None or key[0] is not configuration or key[1] is not configuration.q:
            self._k = frame_kinematics(configuration, self.frame)
            self._key = (configuration, configuration.q)
        return self._k


def _scalar_cost(cost: float) -> float:
    # one float: the alignment's two rows are in a basis chosen per state, a cost per row would mean nothing
    return positive("cost", cost)


class RCMTask(Task):
    """The tool's centre line through the incision point (the RCM; paper eqs 6-17).

    Error: the two well-posed rows of ``e_rcm = u_et' x u_er`` (eq 11, in R_e, dimensionless; its
    norm is the sine of the RCM angle): ``B^T e_rcm``, ``B`` an orthonormal basis of the plane
    normal to ``u_er`` (as :meth:`qpucm.RCMTask.evaluate`; no rows when the incision is at O_e).
    Jacobian: ``B^T L_ercm J_e`` (2 x nv; eq 13 chained with the frame's LOCAL Jacobian). ``B``
    turns with the state, so ``d(B^T e_rcm)/dq`` also holds a rotation of the error in that plane,
    ``O(||e_rcm||)`` relative, which the Jacobian leaves out; the rate of ``||e_rcm||`` is exact.

    Args:
        frame: the name of the frame R_e of the Pink model that carries the tool.
        tool: the tool, in R_e.
        incision_point: the incision ``O_r`` in the world: a point (3,) [m] or a pose.
        cost: weight of the error in Pink's objective [cost] (per unit of ``e_rcm``), > 0.
        gain: Pink's task gain in [0, 1] (qpucm's ``lam`` [1/s] is ``gain / dt``).
        lm_damping: Pink's Levenberg-Marquardt damping (unitless).
    """

    def __init__(
        self,
        frame: str,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        cost: float = 1.0,
        gain: float = 1.0,
        lm_damping: float = 0.0,
    ) -> None:
        super().__init__(cost=_scalar_cost(cost), gain=gain, lm_damping=lm_damping)
        self.read = FrameReader(frame)
        self.task: qt.RCMTask = self._qpucm_task(tool, incision_point)

    def _qpucm_task(self, tool: Tool, incision_point: ArrayLike | pin.SE3) -> qt.RCMTask:
        return qt.RCMTask(tool, incision_point)  # its lam is unused: Pink's gain sets the rate

    @property
    def frame(self) -> str:
        """The frame R_e that carries the tool."""
        return self.read.frame

    def record(self, configuration: Configuration) -> qt.TaskRecord:
        """The qpucm task's record at ``configuration`` (rows over the tangent space)."""
        return self.task.evaluate(self.read(configuration))

    def distances(self, configuration: Configuration) -> tuple[float, float]:
        """``(||d_rcm|| [m], RCM angle [rad])`` at ``configuration``."""
        return self.task.state.distances(self.read(configuration))

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        """``B^T e_rcm`` (2,), dimensionless (see the class)."""
        return self.record(configuration).error

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        """``B^T L_ercm J_e`` (2, nv) (see the class)."""
        return self.record(configuration).jacobian

    def __repr__(self) -> str:
        name = type(self).__name__
        return f"{name}(frame={self.frame!r}, cost={self.cost}, gain={self.gain}, lm_damping={self.lm_damping})"


class UCMTask(RCMTask):
    """The alignment of :class:`RCMTask` weighted by the UCM's virtual spring (paper eqs 42-43).

    The task's whole contribution to Pink's objective (rows and target together, as eq 42) is
    scaled by ``alpha_obs(||d_rcm||)^2``: none in the free region ``||d_rcm|| <= d_min``, the full
    alignment from ``d_max`` on. Error and Jacobian are :class:`RCMTask`'s. Pair it with a
    :class:`~qpucm.pink.UCMWallBarrier` for the wall ``d_cri``.

    Args:
        frame, tool, incision_point, cost, gain, lm_damping: as :class:`RCMTask`.
        d_min, d_max: free / safe radii [m], ``0 < d_min < d_max``.
        weight: "smooth" (default) or "paper" (see :class:`qpucm.tasks.UCMWeight`).
    """

    def __init__(
        self,
        frame: str,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        d_min: float = 1e-3,
        d_max: float = 1.25e-3,
        weight: WeightKind = "smooth",
        cost: float = 1.0,
        gain: float = 1.0,
        lm_damping: float = 0.0,
    ) -> None:
        self._weight = (d_min, d_max, weight)
        super().__init__(frame, tool, incision_point, cost, gain, lm_damping)

    def _qpucm_task(self, tool: Tool, incision_point: ArrayLike | pin.SE3) -> qt.RCMTask:
        d_min, d_max, weight = self._weight
        return qt.UCMTask(tool, incision_point, 1.0, d_min, d_max, weight)

    def compute_qp_objective(self, configuration: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Pink's ``(H, c)`` of the alignment, scaled by ``alpha_obs(||d_rcm||)^2``."""
        w2 = self.record(configuration).weight ** 2
        if w2 == 0.0:
            return np.zeros((configuration.model.nv, configuration.model.nv)), np.zeros(configuration.model.nv)
        H, c = super().compute_qp_objective(configuration)
        return w2 * H, w2 * c


class PathFollowingTask(Task):
    """The tool tip along ``path`` at the tissue speed ``v_tis`` (paper eqs 1-5).

    Each control step, :meth:`update` advances the progress along the path and sets the step's goal
    ``p_goal = O_t + dt v_t`` (in R_r [m]), with ``v_t`` the tip velocity of eq 2 (qpucm's
    :class:`~qpucm.PathFollowingTask` target). Error: ``e = O_t(q) - p_goal`` (R_r [m]); Jacobian:
    ``rRe (I, -[V_et]x) J_e`` (3 x nv; eq 5 chained with the frame's LOCAL Jacobian), its exact
    derivative. With ``gain`` 1, ``J dq = -e`` moves the tip by ``dt v_t``: the tissue speed.

    Args:
        frame: the name of the frame R_e of the Pink model that carries the tool.
        tool: the tool, in R_e.
        incision: the incision frame R_r in the world (or a point, R_r parallel to the world).
        path: the path, in R_r.
        v_tis: tissue speed [m/s], > 0.
        beta: return gain [1/s], < 0.
        window: how far ahead [m] the projection on the path may look.
        cost: weight [cost/m] of the error, a float or one per axis of R_r (3,).
        gain: Pink's task gain in [0, 1]; below 1 the tip is slower than ``v_tis``.
        lm_damping: Pink's Levenberg-Marquardt damping (unitless).
    """

    def __init__(
        self,
        frame: str,
        tool: Tool,
        incision: ArrayLike | pin.SE3,
        path: Path,
        v_tis: float = 2e-3,
        beta: float = -3.0,
        window: float = 2e-3,
        cost: float | Sequence[float] | np.ndarray = 1.0,
        gain: float = 1.0,
        lm_damping: float = 0.0,
    ) -> None:
        weight = positive("cost", cost) if np.ndim(cost) == 0 else vector("cost", cost, 3)
        super().__init__(cost=weight, gain=gain, lm_damping=lm_damping)
        self.read = FrameReader(frame)
        self.task = qt.PathFollowingTask(tool, incision, path, positive("v_tis", v_tis), negative("beta", beta), window)
        #: the tip's goal for this step in R_r [m], set by :meth:`update`
        self.goal: Array | None = None
        #: the qpucm task's status at the last update: "ok" or "end of path"
        self.status = "ok"

    @property
    def frame(self) -> str:
        """The frame R_e that carries the tool."""
        return self.read.frame

    @property
    def at_end(self) -> bool:
        """True once the last :meth:`update` found the tip at the path's end."""
        return self.status == "end of path"

    @property
    def progress(self) -> float:
        """The arc length reached on the path [m]."""
        return self.task.tracker.s

    def reset(self) -> None:
        """Back to the start of the path, with no goal."""
        self.task.reset()
        self.goal, self.status = None, "ok"

    def update(self, configuration: Configuration, dt: float) -> qt.TaskRecord:
        """Advance the progress along the path and set the goal of a step of ``dt`` [s] (call once
        per control step, before ``solve_ik`` with the same ``dt``); returns qpucm's record."""
        k = self.read(configuration)
        record = self.task.evaluate(k)
        self.goal = self.task.feature(k.oMe) + positive("dt", dt) * record.target
        self.status = record.status
        return record

    def path_error(self, configuration: Configuration) -> Array:
        """``d_pf``: the tip minus its projection on the path (R_r [m]), without advancing the progress."""
        return self.task.error(self.read(configuration).oMe)

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        """``O_t(q) - p_goal`` (3,) in R_r [m]."""
        if self.goal is None:
            raise TargetNotSet("PathFollowingTask: call update(configuration, dt) before solve_ik")
        return self.task.feature(self.read(configuration).oMe) - self.goal

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        """``rRe (I, -[V_et]x) J_e`` (3, nv)."""
        k = self.read(configuration)
        assert k.J_e is not None
        return chained(self.task.jacobian(k.oMe), k.J_e)

    def __repr__(self) -> str:
        return (
            f"PathFollowingTask(frame={self.frame!r}, v_tis={self.task.v_tis}, beta={self.task.beta}, "
            f"cost={self.cost}, gain={self.gain}, lm_damping={self.lm_damping})"
        )
