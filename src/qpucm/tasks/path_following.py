"""Path-following task: the tool tip advances along the path at the tissue speed (eqs 1-5)."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._array import Array
from .._jit import dot3, kernel
from .._validate import negative, positive
from ..geometry.tool import Tool
from ..kinematics import NO_ROBOT, Kinematics
from ..paths import Path, PathPoint, PathTracker
from ..paths.path import track
from .incision_point import as_incision_frame
from .task import Space, Task, TaskRecord
from .tip import TipKinematics, tip_rows


def tip_velocity(d_pf: Array, k_p: Array, v_tis: float, beta: float) -> Array:
    """``v_t = alpha k_p + beta d_pf`` with ``||v_t|| = v_tis`` (eqs 2-4, erratum 3).

    ``alpha = sqrt(v_tis^2 - ||beta d_pf||^2)``; when the return velocity alone
    exceeds ``v_tis``, ``alpha = 0`` and the return velocity is scaled down to
    ``v_tis`` so that the tissue speed is never exceeded. Units: [m], [m/s].
    """
    return _tip_velocity(np.asarray(d_pf, dtype=float), np.asarray(k_p, dtype=float), float(v_tis), float(beta))


@kernel
def _tip_velocity(d_pf: Array, k_p: Array, v_tis: float, beta: float) -> Array:
    v_ret = beta * d_pf
    n2 = dot3(v_ret, v_ret)
    if n2 < v_tis * v_tis:
        return np.sqrt(v_tis * v_tis - n2) * k_p + v_ret
    return v_ret * (v_tis / np.sqrt(n2))


@kernel
def _path_following_step(
    M: Array,
    rRo: Array,
    r_p: Array,
    tip: Array,
    pts: Array,
    dirs: Array,
    lens: Array,
    arc: Array,
    window: float,
    progress: Array,
    cursor: NDArray[np.int64],
    v_tis: float,
    beta: float,
    J_e: Array,
    d_pf: Array,
    v_t: Array,
    J: Array,
) -> bool:
    """:meth:`PathFollowingTask.evaluate` compiled, for the pose ``M`` (4 x 4, homogeneous) of R_e and the
    incision frame ``(rRo^T, r_p)``: advances the tracker (``progress``, ``cursor``), writes ``d_pf``, the tip
    velocity ``v_t`` and the tip's Jacobian ``J`` (:func:`~.tip.tip_rows`), and returns whether the end is
    reached."""
    q = np.empty(3)
    tip_rows(M, rRo, r_p, tip, J_e, q, J)
    projected = np.empty(6)  # what track writes: s, segment, at the end (1/0), the point (3)
    track(q, pts, dirs, lens, arc, window, progress, cursor, projected)
    d_pf[:] = q - projected[3:6]
    at_end = projected[2] > 0.0
    if at_end:
        v_t[:] = 0.0
    else:
        v_t[:] = _tip_velocity(d_pf, dirs[int(projected[1])], v_tis, beta)
    return at_end


class PathFollowingTask(Task):
    """Make the tool tip follow ``path`` (defined in R_r) at speed ``v_tis``.

    Error ``d_pf = O_t - p_p`` (eq 1, in R_r [m]); feature: the tip ``O_t`` in R_r,
    whose rate is ``rRe L_epf v_e`` with ``L_epf = (I, -[V_et]x)`` (eq 5); target:
    the tip velocity of eq 2. The task keeps the progress along the path: each
    :meth:`evaluate` advances it (:class:`~qpucm.paths.PathTracker`); :meth:`error`
    does not.

    Args:
        tool: the tool, in R_e.
        incision: the incision frame R_r in the world (or a point, R_r parallel to the world).
        path: the path, in R_r.
        v_tis: tissue speed [m/s], > 0.
        beta: return gain [1/s], < 0.
        window: how far ahead [m] the projection may look (see :class:`PathTracker`).
    """

    name = "path_following"

    def __init__(
        self,
        tool: Tool,
        incision: ArrayLike | pin.SE3,
        path: Path,
        v_tis: float = 2e-3,
        beta: float = -3.0,
        window: float = 2e-3,
    ) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision", incision)
        self.path = path
        self.v_tis = positive("v_tis", v_tis)
        self.beta = negative("beta", beta)
        self.tracker: PathTracker = path.tracker(positive("window", window))
        self._tip = TipKinematics(tool, self.incision)

    def reset(self) -> None:
        """Put the progress back to the start of the path."""
        self.tracker.reset()

    def _project(self, oMe: pin.SE3, tracker: PathTracker) -> tuple[Array, PathPoint]:
        tip = self._tip.position(oMe)
        return tip, tracker._project(tip)

    def feature(self, oMe: pin.SE3) -> Array:
        """The tool tip ``O_t`` in R_r [m]."""
        return self._tip.position(oMe)

    def error(self, oMe: pin.SE3) -> Array:
        """``d_pf`` in R_r [m], without advancing the progress."""
        tip, pp = self._project(oMe, copy.copy(self.tracker))
        return tip - pp.point

    def jacobian(self, oMe: pin.SE3) -> Array:
        return self._tip.jacobian(oMe)

    def evaluate(self, k: Kinematics) -> TaskRecord:
        tr, path, tip, J_e = self.tracker, self.path, self._tip, k.J_e
        d_pf, v_t, J = np.empty(3), np.empty(3), np.empty((3, 6 if J_e is None else J_e.shape[1]))
        at_end = _path_following_step(
            k.oMe.homogeneous, tip.rRo, tip.r_p, tip.tip,
            path._points, path._dirs, path._lens, path._arc, tr.window, tr._progress, tr._cursor,
            self.v_tis, self.beta, NO_ROBOT if J_e is None else J_e, d_pf, v_t, J,
        )  # fmt: skip
        space: Space = "twist" if J_e is None else "joint"
        status = "end of path" if at_end else "ok"
        # every field in order, by tuple.__new__ (the named tuple's own __new__ is a Python call; docs/speed.md)
        return tuple.__new__(TaskRecord, (self.name, d_pf, J, v_t, 0.0, 1.0, None, status, space, ""))
