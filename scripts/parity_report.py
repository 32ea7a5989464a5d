"""Measure the HQP/projection parity at the states of tests/test_backend_parity.py (README numbers).

Run: python scripts/parity_report.py
"""

import pathlib
import sys

import numpy as np

import qpucm

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from test_backend_parity import SCENARIOS, _inside, _states  # noqa: E402

print("| scenario | states | " + " | ".join(qpucm.hierarchy.SOLVERS) + " | paper projector (median) |")
print("|---|---|" + "---|" * (len(qpucm.hierarchy.SOLVERS) + 1))
for name in SCENARIOS:
    sc = qpucm.scenarios.load(name)
    states = _states(sc, 25, seed=SCENARIOS.index(name))
    refs = [_inside(qpucm.Controller(sc)).step(oMe) for oMe in states]
    kept = [
        (o, r)
        for o, r in zip(states, refs, strict=True)
        if r.status not in ("saturated", "damped") and r.region != "critical"
    ]
    cells = []
    for solver in qpucm.hierarchy.SOLVERS:
        worst = 0.0
        for oMe, ref in kept:
            cmd = _inside(qpucm.Controller(sc, backend="hqp", solver=solver)).step(oMe)
            worst = max(worst, np.linalg.norm(cmd.velocity - ref.velocity) / np.linalg.norm(ref.velocity))
        cells.append(f"{worst:.1e}")
    paper = [
        np.linalg.norm(_inside(qpucm.Controller(sc, projector="paper")).step(o).velocity - r.velocity)
        / np.linalg.norm(r.velocity)
        for o, r in kept
    ]
    print(f"| {name} | {len(kept)} | " + " | ".join(cells) + f" | {np.median(paper):.2g} |", flush=True)
