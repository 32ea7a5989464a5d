"""The paper's experiments (sec. 7.2-7.3) on the paper's robot: the table of docs/reproduction.md.

The three ``bench-*`` scenarios on the hexapod model (``robot="hexapod"``), both backends, without
and with the camera. The camera is that of ``scripts/camera_report.py``: 20 Hz, 0.05 mm and 0.05
deg of Gaussian noise (std per axis), 50 ms of latency, the inside phase starting when the measured
tip is within 0.3 mm of the incision and the measured angle below 0.5 deg; its rows average five
noise seeds (done: how many reached the end; joint_limit_violation and travel: the worst seed).
Errors are at the true pose, over the inside phase; each cell is *ours / paper's experiment*.
"travel": the largest share of its range [%] any joint used (|q| / q_max, the ranges are centred).

Run: python scripts/hexapod_bench_report.py
"""

import math

import numpy as np

import qpucm

NAMES = ("bench-rcm-spiral", "bench-ucm-spiral-straight", "bench-ucm-spiral-curved")
BACKENDS = ("projection", "hqp")
SEEDS = range(5)
CAMERA = {"rate": 20.0, "position_noise": 0.05e-3, "orientation_noise": math.radians(0.05), "latency": 0.05}
TOLERANCES = {"approach_tolerance": 3e-4, "angle_tolerance": math.radians(0.5)}
STATS = ("median", "mean", "std")


def travel(r: qpucm.Result) -> float:
    """The largest |q| / q_max over the run and the joints [%]."""
    assert r.robot is not None
    return float(100.0 * np.max(np.abs(r.trajectory.q) / r.robot.q_max))


def number(x: float) -> str:
    """``x`` to 2 significant digits; "0" below 1e-9 (the straight insertion is followed exactly)."""
    return f"{x:.2g}" if abs(x) >= 1e-9 else "0"


def row(name: str, camera: bool, backend: str) -> str:
    sc = qpucm.scenarios.load(name, **(TOLERANCES if camera else {}))
    sensors = [qpucm.PoseSensor(**CAMERA, seed=s) for s in SEEDS] if camera else [None]
    runs = [qpucm.simulate(sc, backend=backend, robot="hexapod", sensor=sensor) for sensor in sensors]
    assert sc.paper is not None
    error = "rcm_angle_deg" if sc.mode == "rcm" else "ucm_lateral_mm"
    done = sum(r.completed for r in runs)
    cells = [
        f"`{name}`",
        "20 Hz" if camera else "-",
        backend,
        ("yes" if done == len(runs) else "no") + (f" ({done}/{len(runs)})" if camera else ""),
        f"{max(r.metrics['joint_limit_violation'] for r in runs):g}",
        f"{max(travel(r) for r in runs):.0f} %",
    ]
    for metric in (error, "pf_mm"):
        ours = [number(float(np.mean([r.metrics[metric][stat] for r in runs]))) for stat in STATS]
        paper = [f"{sc.paper.values[f'{metric}.{stat}']:g}" for stat in STATS]
        cells.append(f"{error}: " * (metric == error) + " / ".join(ours) + " (paper " + " / ".join(paper) + ")")
    if sc.mode == "ucm":
        cells.append(f"{max(r.metrics['ucm_lateral_mm']['max'] for r in runs):.2f} (d_cri {1e3 * sc.d_cri:g})")
    else:
        cells.append("-")
    return "| " + " | ".join(cells) + " |"


print(
    "| scenario | camera | backend | done | joint_limit_violation | travel "
    "| error, median / mean / std | pf_mm, median / mean / std | ucm_lateral_mm max |"
)
print("|---|---|---|---|---|---|---|---|---|")
for name in NAMES:
    for camera in (False, True):
        for backend in BACKENDS:
            print(row(name, camera, backend), flush=True)
