"""The benchmark runs and prints its tables (a smoke test: no timing is asserted here)."""

from __future__ import annotations

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_bench_step_quick_run_prints_every_table() -> None:
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_step.py"), "--quick"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    for heading in (
        "## Anchors",
        "## Whole closed-loop runs",
        "## Controller step, inside phase",
        "## Scaling with the number of priority levels",
        "## Scaling with the number of joints",
        "## Memory",
        "## Whole scenario",
    ):
        assert heading in out.stdout
    assert "Pink plain: solve_ik + integrate_inplace (daqp)" in out.stdout  # the peer is measured, not skipped
    assert "Pink solve_ik (daqp)" in out.stdout
    section = out.stdout.split("## Whole closed-loop runs")[1].split("\n## ")[0]
    whole = [line for line in section.splitlines() if line.startswith(("| paper-rcm-helix", "| paper-ucm-murocs"))]
    assert len(whole) == 10 and all("nan" not in row for row in whole)  # 3 of them the anatomy case
    rows = [line for line in out.stdout.splitlines() if line.startswith(("| rcm |", "| ucm |"))]
    assert len(rows) == 2 * (3 * 6 + 1)  # 2 modes x 3 robots x 6 hqp/projection, + the paper projector
    assert all("nan" not in row for row in rows)
