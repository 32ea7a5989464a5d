"""The compiled inside phase of the RCM mode (qpucm.inside_rcm) against the general path, over whole runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from qpucm import CurvedTool, scenarios
from qpucm.controller import Controller

CASES = [
    (backend, solver, robot, projector, tool)
    for tool in ("straight", "curved")
    for backend, solver, robot, projector in [
        ("projection", None, None, "exact"),
        ("projection", None, None, "paper"),
        ("projection", None, "panda", "exact"),
        ("hqp", "daqp-hierarchical", None, "exact"),
        ("hqp", "daqp-hierarchical", "panda", "exact"),
        ("hqp", "daqp-hierarchical", "hexapod", "exact"),
    ]
] + [("hqp", "daqp", "panda", "exact", "straight")]  # the cascade, through the general solver path


def _scenario(tool: str) -> scenarios.Scenario:
    sc = scenarios.load("paper-rcm-helix")
    if tool == "curved":  # the same run with a curved tool (a bent needle-holder)
        sc = dataclasses.replace(sc, tool=CurvedTool(radius=0.2, arc_length=0.12))
    return sc


@pytest.mark.parametrize("backend,solver,robot,projector,tool", CASES)
def test_the_compiled_inside_phase_gives_the_general_paths_commands(
    backend: str, solver: str | None, robot: str | None, projector: str, tool: str
) -> None:
    """Both controllers see the same states (the compiled one drives the loop); every command agrees
    to round-off (a few products are summed in another order), statuses and notes exactly.

    DAQP's hierarchical mode on a redundant robot is the exception: its solution in the
    directions the tasks leave almost free (the Panda's last, least-squares ``no_spin`` level)
    jumps with round-off of the problem (1e-16 in the stack moved joint velocities by 1e-4,
    and the warm starts then part), so there the commands are compared on the tasks' rows. The
    cascade is compared to 1e-6, as in the parity tests (on the curved-tool Panda run its answer
    also moves with round-off at some steps: not compared there)."""
    weak_null_space = solver == "daqp-hierarchical" and robot == "panda"
    tol = 1e-9 if solver in (None, "daqp-hierarchical") else 1e-6  # iterative solvers: their tolerance
    sc = _scenario(tool)
    fast = Controller(sc, backend=backend, solver=solver, robot=robot, projector=projector)  # type: ignore[arg-type]
    slow = Controller(sc, backend=backend, solver=solver, robot=robot, projector=projector)  # type: ignore[arg-type]
    assert fast._inside is not None
    slow._inside = None
    model = None if fast.robot is None else fast.robot.model
    state = fast.start_state
    inside = 0
    for _ in range(8000):
        a, b = fast.step(state), slow.step(state)
        assert (a.phase, a.region, a.stack, a.status, a.notes) == (b.phase, b.region, b.stack, b.status, b.notes)
        if weak_null_space:  # DAQP's answer in the redundancy left below the tasks moves with round-off
            for J in (slow.rcm.jacobian(b.oMe), slow.path_following.jacobian(b.oMe)):
                task = float(np.abs(J @ b.twist).max()) + 1e-9
                assert float(np.abs(J @ (a.twist - b.twist)).max()) <= 1e-4 * task
        else:
            scale = max(1.0, float(np.abs(b.velocity).max()))
            np.testing.assert_allclose(a.velocity, b.velocity, rtol=0.0, atol=tol * scale)
            np.testing.assert_allclose(a.twist, b.twist, rtol=0.0, atol=tol * max(1.0, float(np.abs(b.twist).max())))
        np.testing.assert_allclose(np.array(a.errors), np.array(b.errors), rtol=1e-9, atol=1e-15)
        inside += a.phase == "inside"
        if a.phase == "done" or inside == 1500:
            break
        dx = a.velocity * sc.dt
        state = a.oMe * pin.exp6(dx) if model is None else pin.integrate(model, state, dx)
    assert inside == 1500 or a.phase == "done", inside  # the compiled path was exercised


def test_a_custom_tool_takes_the_general_path() -> None:
    from qpucm.geometry.straight_tool import StraightTool

    class Longer(StraightTool):
        pass

    sc = dataclasses.replace(scenarios.load("paper-rcm-helix"), tool=Longer(0.2))
    assert Controller(sc)._inside is None
    assert Controller(scenarios.load("bench-ucm-spiral-straight"))._inside is None  # UCM: the general path
