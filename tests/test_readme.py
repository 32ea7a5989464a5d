"""The README's library examples run as they are written."""

from __future__ import annotations

import pathlib
import re

import numpy as np
import pytest

import qpucm

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def _run(block: str) -> dict[str, object]:
    namespace: dict[str, object] = {}
    exec(compile(block, str(README), "exec"), namespace)
    return namespace


def test_the_readme_has_its_two_python_examples() -> None:
    assert len(BLOCKS) == 2, "the README has the library example and the stack example"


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
