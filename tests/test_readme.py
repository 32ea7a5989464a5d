"""The README's library examples run as they are written."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import qpucm

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def _run(block: str) -> dict[str, object]:
    namespace: dict[str, object] = {}
    exec(compile(block, str(README), "exec"), namespace)
    return namespace


def test_the_readme_has_its_three_python_examples() -> None:
    assert len(BLOCKS) == 3, "the README has the library example, the stack example and the anatomy example"


def test_the_library_example_runs() -> None:
    ns = _run(BLOCKS[0])
    hqp, cmd = ns["hqp"], ns["cmd"]
    assert hqp.metrics["joint_limit_violation"] == 0.0  # type: ignore[attr-defined]
    assert hqp.trajectory.q.shape[1] == 7  # type: ignore[attr-defined]
    assert cmd.velocity.shape == (6,) and np.all(np.isfinite(cmd.velocity))  # type: ignore[attr-defined]
    assert cmd.status != "failed"  # type: ignore[attr-defined]


def test_the_stack_example_runs() -> None:
    missing = [name for name in ("Stack", "PAPER_STACK") if not hasattr(qpucm, name)]
    if missing:  # the stack API is being built in another branch; this test runs once it is merged
        pytest.skip(f"qpucm has no {', '.join(missing)} yet")
    cmd = _run(BLOCKS[1])["cmd"]
    assert cmd.velocity.shape == (6,) and np.all(np.isfinite(cmd.velocity))  # type: ignore[attr-defined]
    assert cmd.status != "failed"  # type: ignore[attr-defined]


def test_the_anatomy_example_runs() -> None:
    ns = _run(BLOCKS[2])
    sc, r = ns["sc"], ns["r"]
    assert sc.stack is qpucm.CLEARANCE_STACK  # type: ignore[attr-defined]
    assert r.metrics["outcome"] == "completed" and r.metrics["collision_steps"] == 0  # type: ignore[attr-defined]
    assert r.metrics["clearance_mm"]["min"] >= 0.5 - 1e-3  # type: ignore[attr-defined]


def test_the_readme_gives_the_test_count_and_the_tests_that_need_chromium() -> None:
    root = README.parent
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-o", "addopts=", "-p", "no:cacheprovider", "tests"],
        cwd=root, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    ids = [line for line in out.stdout.splitlines() if line.startswith("tests/")]
    chromium = [i for i in ids if "::test_exported_replay_renders_in_headless_chromium" in i]
    text = " ".join(README.read_text(encoding="utf-8").split())
    said = re.search(
        r"(\d+) tests; the (\d+) of `tests/test_replay\.py::(\w+)` need Chromium.*?: (\d+) pass then", text
    )
    assert said, "the README's quick start gives the test count and says which tests need Chromium"
    total, need, name, without = int(said[1]), int(said[2]), said[3], int(said[4])
    assert name == "test_exported_replay_renders_in_headless_chromium"
    assert (total, need, without) == (len(ids), len(chromium), len(ids) - len(chromium)), (
        f"pytest collects {len(ids)} tests, {len(chromium)} of them need Chromium: update the README"
    )
