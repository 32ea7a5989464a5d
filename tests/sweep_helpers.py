"""Shared by the sweep tests: short specs, the console script, and how to read a sweep folder."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
from typing import Any

# the console script installed beside this interpreter (pip install -e .), else the module
_SCRIPT = pathlib.Path(sys.executable).with_name("qpucm")
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "qpucm"]

# 6 s of paper-rcm-helix: the approach, then about 70 steps inside (so the inside metrics are numbers)
SHORT = 'scenario = "paper-rcm-helix"\nbackends = {backends}\n[grid]\nlam = {lams}\nduration = [{duration}]\n'


def spec_text(lams: str = "[0.1, 1.0, 10.0]", backends: str = '["projection"]', duration: float = 6.0) -> str:
    return SHORT.format(lams=lams, backends=backends, duration=duration)


def qpucm(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COMMAND, *args], capture_output=True, text=True, timeout=timeout)


def records(out: pathlib.Path) -> dict[str, dict[str, Any]]:
    """The case records of a sweep folder, by key."""
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "cases").glob("*.json"))}


def results(out: pathlib.Path) -> dict[str, dict[str, Any]]:
    """What must not depend on where a case ran: everything but ``run`` (host, pid, wall time), as JSON text."""
    return {k: json.dumps({f: v for f, v in r.items() if f != "run"}, sort_keys=True) for k, r in records(out).items()}
