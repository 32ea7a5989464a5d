"""Where limits bind, projection against hqp (the README numbers; the same set-ups as tests/test_limits.py).

Run: python scripts/limits_report.py
"""

import dataclasses

import numpy as np
import pinocchio as pin

import qpucm
from qpucm.paths import Line, concat

MM = 1e-3


def deep_helix() -> qpucm.Scenario:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    shift = pin.SE3(np.eye(3), np.array([0.0, 30 * MM, 0.0]))
    return sc.replace(path=concat(Line([0, 0, 0], [0, 30 * MM, 0]), sc.path.transformed(shift)), duration=60.0)


def panda_tight_joint(joint: int, margin: float) -> tuple[qpucm.Scenario, qpucm.robots.Robot]:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    robot, q0 = qpucm.robots.place_for("panda", sc)
    if margin > 0:
        limit = dataclasses.replace(robot, q_max=np.where(np.arange(7) == joint, q0 + margin, robot.q_max))
    else:
        limit = dataclasses.replace(robot, q_min=np.where(np.arange(7) == joint, q0 + margin, robot.q_min))
    return sc, limit


CASES = {
    "hexapod, helix 30 mm deeper (y travel)": lambda: (deep_helix(), "hexapod"),
    "panda, joint 6 limited to +0.06 rad": lambda: panda_tight_joint(5, 0.06),
    "panda, joint 4 limited to -0.05 rad": lambda: panda_tight_joint(3, -0.05),
}

print("| case | backend | joint_limit_violation | rcm_angle_deg.mean | rcm_angle_deg.max | pf_mm.median | done |")
print("|---|---|---|---|---|---|---|")
for label, make in CASES.items():
    sc, robot = make()
    for backend in qpucm.BACKENDS:
        m = qpucm.simulate(sc, backend=backend, robot=robot).metrics
        print(
            f"| {label} | {backend} | {m['joint_limit_violation']:.3g} | {m['rcm_angle_deg']['mean']:.2g} | "
            f"{m['rcm_angle_deg']['max']:.2g} | {m['pf_mm']['median']:.3g} | {'yes' if m['completed'] else 'no'} |",
            flush=True,
        )
