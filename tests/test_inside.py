"""The compiled inside phase (qpucm.inside) against the general path, over whole runs, RCM and UCM."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from qpucm import CurvedTool, scenarios
from qpucm.controller import Controller
from qpucm.geometry.straight_tool import StraightTool

BACKENDS = [
    ("projection", None, None, "exact"),
    ("projection", None, None, "paper"),
    ("projection", None, "panda", "exact"),
    ("hqp", "daqp-hierarchical", None, "exact"),
    ("hqp", "daqp-hierarchical", "panda", "exact"),
    ("hqp", "daqp-hierarchical", "hexapod", "exact"),
]
# Left out: DAQP's hierarchical mode on the hexapod in UCM, where it fails at some steps depending on
# its warm start (the two controllers' working sets part at 1e-8 and one reports "degraded" where the
# other does not); the projection backend and the cascade cover the hexapod's UCM records.
CASES = (
    [
        (scenario, *backend)
        for scenario in ("paper-rcm-helix", "rcm-curved", "bench-ucm-spiral-straight", "paper-ucm-murocs")
        for backend in BACKENDS
        if not (scenario.startswith(("bench-ucm", "paper-ucm")) and backend[1:3] == ("daqp-hierarchical", "hexapod"))
    ]
    + [
        ("bench-ucm-spiral-straight", "projection", None, "hexapod", "exact"),
        ("bench-ucm-spiral-straight", "hqp", "daqp", "hexapod", "exact"),
    ]
    + [  # the cascade, through the general solver path
        ("paper-rcm-helix", "hqp", "daqp", "panda", "exact"),
        ("bench-ucm-spiral-straight", "hqp", "daqp", "panda", "exact"),
    ]
)


def _scenario(name: str) -> scenarios.Scenario:
    if name == "rcm-curved":  # paper-rcm-helix with a curved tool (a bent needle-holder)
        return dataclasses.replace(scenarios.load("paper-rcm-helix"), tool=CurvedTool(radius=0.2, arc_length=0.12))
    return scenarios.load(name)


@pytest.mark.parametrize("scenario,backend,solver,robot,projector", CASES)
def test_the_compiled_inside_phase_gives_the_general_paths_commands(
    scenario: str, backend: str, solver: str | None, robot: str | None, projector: str
) -> None:
    """Both controllers see the same states (the compiled one drives the loop); every command agrees
    to round-off (a few products are summed in another order), statuses and notes exactly.

    DAQP's hierarchical mode on a redundant robot is the exception: its solution in the
    directions the tasks leave almost free (the Panda's last, least-squares ``no_spin`` level)
    jumps with round-off of the problem (1e-16 in the stack moved joint velocities by 1e-4,
    and the warm starts then part), so there the commands are compared on the tasks' rows. The
    cascade is compared to 1e-6, as in the parity tests (on a curved-tool Panda run its answer
    also moves with round-off at some steps: not compared there)."""
    weak_null_space = solver == "daqp-hierarchical" and robot == "panda"
    # iterative solvers: their tolerance; DAQP's hierarchical mode with a robot: 1e-16 in the problem
    # moved the hexapod's UCM command by 2e-6 relative (its regularised solve)
    tol = 1e-9 if solver is None or (solver == "daqp-hierarchical" and robot is None) else 1e-5
    sc = _scenario(scenario)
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
    assert inside == 1500 or (a.phase == "done" and inside > 200), inside  # the compiled path was exercised


def test_a_custom_tool_takes_the_general_path() -> None:
    class Longer(StraightTool):
        pass

    for name in ("paper-rcm-helix", "bench-ucm-spiral-straight"):
        assert Controller(scenarios.load(name))._inside is not None
        assert Controller(dataclasses.replace(scenarios.load(name), tool=Longer(0.2)))._inside is None
