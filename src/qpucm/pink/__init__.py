"""qpucm's incision tasks as Pink tasks and barriers (optional extra: ``pip install 'qpucm[pink]'``).

A Pink user adds an incision constraint to ``pink.solve_ik`` on any ``pink.Configuration``: the tool
is mounted on a frame of the user's model (R_e, named by ``frame``), and the tasks evaluate this
project's own tasks (:mod:`qpucm.tasks`) there, their twist rows chained with the frame's LOCAL
Jacobian (:func:`qpucm.kinematics.chained`). Pink's conventions hold: a task asks
``J(q) dq = -gain e(q)`` with ``J = de/dq``; a barrier asks ``dh/dq dq / dt >= -gain h(q)``.

- :class:`RCMTask`: the alignment (the tool's centre line through the incision point);
- :class:`UCMTask`: the same, weighted by the UCM's ``alpha_obs(||d_rcm||)``;
- :class:`PathFollowingTask`: the tool tip along a path at the tissue speed (call ``update`` each step);
- :class:`UCMWallBarrier`: the hole's wall ``||d_rcm|| <= d_cri``.
"""

try:
    import pink as _pink  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised in a subprocess without Pink
    raise ImportError(
        "qpucm.pink needs Pink (the pin-pink package): install the extra with pip install 'qpucm[pink]'"
    ) from exc

from .barriers import UCMWallBarrier
from .tasks import PathFollowingTask, RCMTask, UCMTask, frame_kinematics

__all__ = ["PathFollowingTask", "RCMTask", "UCMTask", "UCMWallBarrier", "frame_kinematics"]
