"""The compiled kernels' disk cache is checked against the whole package's sources, not only the kernel's own
file: a kernel calling one of another module recompiles when that module changes (numba alone would not)."""

from __future__ import annotations

import os
import pathlib

import numba

from qpucm import _jit
from qpucm.hierarchy import projection
from qpucm.tasks import incision_state


def test_the_stamp_follows_every_source_file_content_not_its_time(tmp_path: pathlib.Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    (tmp_path / "notes.txt").write_text("not a source\n")
    first = _jit.package_stamp(str(tmp_path))
    os.utime(tmp_path / "a.py", (1.0, 1.0))  # a checkout that leaves the content as it was
    (tmp_path / "notes.txt").write_text("changed\n")
    assert _jit.package_stamp(str(tmp_path)) == first
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")  # an edit in another module than the caller's
    assert _jit.package_stamp(str(tmp_path)) != first


def test_every_kernel_of_the_package_is_checked_against_the_package_stamp() -> None:
    for kernel in (_jit.dot3, projection.hierarchy_kernel, incision_state._incision_state):
        locator = kernel._cache._impl._locator
        assert type(locator).__name__.startswith("PackageStamped"), type(locator)
        assert locator.get_source_stamp() == _jit.package_stamp()


def _outside(x: float) -> float:
    return 2.0 * x


def test_a_function_outside_the_package_keeps_numba_s_own_check() -> None:
    outside = numba.njit(cache=True)(_outside)
    assert outside(1.5) == 3.0
    assert not type(outside._cache._impl._locator).__name__.startswith("PackageStamped")
