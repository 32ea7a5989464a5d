"""A contract every task meets (Crocoddyl's pattern: one abstract case, a short subclass per task)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import qpucm
from qpucm.paths import Line
from qpucm.tasks import Task

INCISION = pin.SE3(pin.exp3(np.array([0.1, 0.0, -0.2])), np.array([0.0, 0.01, 0.05]))
TOOL = qpucm.CurvedTool(0.025, 0.04)


class TaskContract:
    """Override ``make`` (the task), ``at_zero`` (a pose with zero error) and ``rows``."""

    rows = 3

    def make(self) -> Task:
        raise NotImplementedError

    def at_zero(self) -> pin.SE3:
        raise NotImplementedError

    def away(self) -> pin.SE3:
        return self.at_zero() * pin.exp6(np.array([1e-3, -5e-4, 2e-4, 0.02, -0.01, 0.03]))

    def test_record_shapes(self) -> None:
        rec = self.make().evaluate(qpucm.Kinematics(self.away()))
        assert rec.jacobian.shape == (rec.rows, 6) and rec.rows == self.rows
        assert rec.error.shape == rec.target.shape == (rec.rows,)
        assert np.all(np.isfinite(rec.jacobian))

    def test_zero_error_gives_zero_command(self) -> None:
        rec = self.make().evaluate(qpucm.Kinematics(self.at_zero()))
        np.testing.assert_allclose(rec.error, 0.0, atol=1e-12)
        np.testing.assert_allclose(qpucm.ProjectionHierarchy().solve([rec]).velocity, 0.0, atol=1e-12)

    def test_closed_loop_decreases_the_error(self) -> None:
        task, oMe, h = self.make(), self.away(), qpucm.ProjectionHierarchy()
        norms = []
        for _ in range(100):
            rec = task.evaluate(qpucm.Kinematics(oMe))
            norms.append(np.linalg.norm(rec.error))
            oMe = oMe * pin.exp6(h.solve([rec]).velocity * 0.01)
        assert np.all(np.diff(norms) < 0) and norms[-1] < 0.5 * norms[0]


class TestRCMTask(TaskContract):
    rows = 2

    def make(self) -> Task:
        return qpucm.RCMTask(TOOL, INCISION, lam=1.0)

    def at_zero(self) -> pin.SE3:
        return qpucm.aligned_start(TOOL, INCISION, offset=-5e-3)


class TestApproachTask(TaskContract):
    def make(self) -> Task:
        return qpucm.ApproachTask(TOOL, INCISION, gamma=1.0)

    def at_zero(self) -> pin.SE3:
        return qpucm.aligned_start(TOOL, INCISION, offset=0.0)


class TestPathFollowingTask(TaskContract):
    def at_zero(self) -> pin.SE3:
        return qpucm.aligned_start(TOOL, INCISION, offset=-5e-3)

    def _path(self) -> Line:
        tip = INCISION.actInv(self.at_zero().act(TOOL.tip))  # the path starts at the tip, in R_r
        return Line(tip, tip + np.array([0.0, 0.02, 0.0]))

    def make(self) -> Task:
        # the return velocity beta d_pf (< v_tis here) brings the tip back while it advances
        return qpucm.PathFollowingTask(TOOL, INCISION, self._path(), v_tis=1e-2, beta=-2.0)

    def test_zero_error_gives_zero_command(self) -> None:
        # on the path the command is the advance at v_tis alone, with no return velocity
        task = qpucm.PathFollowingTask(TOOL, INCISION, self._path(), v_tis=2e-3, beta=-2.0)
        rec = task.evaluate(qpucm.Kinematics(self.at_zero()))
        np.testing.assert_allclose(rec.error, 0.0, atol=1e-12)
        np.testing.assert_allclose(rec.target, [0.0, 2e-3, 0.0], atol=1e-15)


class TestUCMTask(TaskContract):
    rows = 2

    def make(self) -> Task:
        return qpucm.UCMTask(TOOL, INCISION, lam=1.0, d_min=1e-4, d_max=2e-4)

    def at_zero(self) -> pin.SE3:
        return qpucm.aligned_start(TOOL, INCISION, offset=-5e-3)


def _complete(value: tuple) -> None:  # type: ignore[type-arg]
    """A named tuple with every field (the hot paths build them by ``tuple.__new__``, which checks nothing)."""
    assert len(value) == len(type(value)._fields), type(value).__name__  # type: ignore[attr-defined]


def test_what_a_step_builds_has_every_field() -> None:
    """Each phase and region of both modes, on both backends: the Kinematics, the Command and its errors at every
    step, then the records of the safe region's tasks and the backend's solution, are complete named tuples."""
    from qpucm.hierarchy.backend import merged

    for name in ("paper-rcm-helix", "paper-ucm-murocs"):
        sc = qpucm.scenarios.load(name)
        for backend in ("projection", "hqp"):
            ctrl = qpucm.Controller(sc, backend=backend)  # type: ignore[arg-type]
            state, seen = ctrl.start_state, set()
            for _ in range(int(sc.duration / sc.dt)):
                k = ctrl._kinematics(state)
                _complete(k)
                cmd = ctrl.step(state)
                _complete(cmd)
                _complete(cmd.errors)
                seen.add((cmd.phase, cmd.region))
                if cmd.phase == "done":
                    break
                state = cmd.oMe * pin.exp6(cmd.velocity * sc.dt)
            assert len(seen) >= (3 if name == "paper-rcm-helix" else 4), seen
            records = {}
            levels = [merged([ctrl._record(t, k, records) for t in lv]) for lv in ctrl._stack.levels["safe"]]
            for rec in records.values():
                _complete(rec)
            _complete(ctrl.backend.solve(levels, ctrl._limits.hard(k, [], qpucm.command.StepEvents())))
            if backend == "projection":
                _complete(ctrl.backend.hierarchy.solve(levels, 6))
