"""Camera feedback as in the paper's experiments (sec. 7): the README's table.

The controller sees the end-effector pose through a :class:`qpucm.PoseSensor` at 20 Hz with
0.05 mm and 0.05 deg of Gaussian noise (std per axis) and 50 ms of latency; the metrics are the
errors at the *true* pose, over the inside phase, averaged over five noise seeds (the worst seed
for the maxima). The inside phase starts when the measured tip is within 0.3 mm of the incision
and the measured angle below 0.5 deg (the defaults, 10 um and 0.06 deg, are below the noise).

Run: python scripts/camera_report.py
"""

import math

import numpy as np

import qpucm

SEEDS = range(5)
CAMERA = {"rate": 20.0, "position_noise": 0.05e-3, "orientation_noise": math.radians(0.05), "latency": 0.05}
TOLERANCES = {"approach_tolerance": 3e-4, "angle_tolerance": math.radians(0.5)}
# paper-rcm-helix has no experiment of its own; the RCM experiment is sec. 7.2 (bench-rcm-spiral)
PAPER = {"paper-rcm-helix": "bench-rcm-spiral"}


def cell(runs: list[qpucm.Result], metric: str) -> str:
    def avg(stat: str) -> float:
        return float(np.mean([r.metrics[metric][stat] for r in runs]))

    worst = max(r.metrics[metric]["max"] for r in runs)
    return f"{avg('mean'):.3g} ± {avg('std'):.2g} ({avg('median'):.3g}), max {worst:.3g}"


def paper(name: str, metric: str) -> str:
    v = qpucm.scenarios.load(PAPER.get(name, name)).paper
    if v is None or f"{metric}.mean" not in v.values:
        return "-"
    p = v.values
    return f"{p[metric + '.mean']:g} ± {p[metric + '.std']:g} ({p[metric + '.median']:g})"


print("| scenario | metric | ours, camera 20 Hz: mean ± std (median), max | paper, experiment: mean ± std (median) |")
print("|---|---|---|---|")
for name in ("paper-rcm-helix", "bench-rcm-spiral", "bench-ucm-spiral-curved"):
    sc = qpucm.scenarios.load(name, **TOLERANCES)
    runs = [qpucm.simulate(sc, sensor=qpucm.PoseSensor(**CAMERA, seed=s)) for s in SEEDS]
    done = sum(r.completed for r in runs)
    metrics = ("rcm_angle_deg", "pf_mm") if sc.mode == "rcm" else ("ucm_lateral_mm", "pf_mm")
    for metric in metrics:
        print(f"| {name} (done {done}/{len(runs)}) | {metric} | {cell(runs, metric)} | {paper(name, metric)} |")
    if sc.mode == "ucm":
        print(f"| {name} | d_cri | {1e3 * sc.d_cri:g} mm | |")
