"""One level's QP of the cascade (:mod:`.qp_cascade`) solved by any solver qpsolvers knows.

``qpsolvers:NAME`` (:data:`~qpucm.hierarchy.hqp.QPSOLVERS_PREFIX`) solves each level with
``qpsolvers.solve_problem(Problem(...), NAME, ...)``. The hard constraints go in as one-sided rows
``G x <= h`` (infinite bounds dropped: not every solver takes them), the kept equalities as
``A x = b``. qpsolvers builds each problem anew: no workspace, no warm start.

The tolerances of :data:`SETTINGS` are asked of the solvers it names (the cascade's levels are
scaled and normalised, so absolute tolerances mean the same on every problem); any other
solver runs with its defaults, as accurate as they make it.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from .hqp import QPSOLVERS_PREFIX, Array, require
from .level_solvers import EPS_ABS, EPS_REL, Outcome, tikhonov_shift

if TYPE_CHECKING:
    from .qp_cascade import LevelQP

SETTINGS: dict[str, dict[str, Any]] = {
    # interior point: gap and feasibility to 1e-12; at their defaults (1e-8) the random stacks of
    # tests/test_hqp_inequality.py came out up to 4e-2 (clarabel) and 5e-4 (piqp) off DAQP's answer
    # (x relative), 1e-9 with these
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12, "tol_ktratio": 1e-10},
    "piqp": {"eps_abs": 1e-12, "eps_rel": 1e-12, "eps_duality_gap_abs": 1e-12, "eps_duality_gap_rel": 1e-12},
    # the native paths' settings (:mod:`.level_solvers`)
    "proxqp": {
        "eps_abs": EPS_ABS,
        "eps_rel": EPS_REL,
        "check_duality_gap": True,
        "eps_duality_gap_abs": EPS_ABS,
        "eps_duality_gap_rel": EPS_REL,
    },
    "osqp": {"eps_abs": EPS_ABS, "eps_rel": EPS_REL, "polishing": False},
    "daqp": {"primal_tol": 1e-10, "eta_prox": 1e-12, "iter_limit": 10_000},
}
"""Keyword arguments to ``qpsolvers.solve_problem`` per solver: its tolerances."""

STRICTLY_CONVEX = frozenset({"ecos", "pyqpmad", "quadprog"})
"""Solvers that refuse a singular ``H`` (qpsolvers' documentation): given ``H + eps I`` and one
proximal step, as the native quadprog (:class:`~qpucm.hierarchy.level_solvers.Quadprog`)."""


class QpsolversLevel:
    """qpsolvers' solver ``name`` (one of ``qpsolvers.available_solvers``) for every level."""

    def __init__(self, name: str) -> None:
        self._qpsolvers = require("qpsolvers", "qpsolvers", QPSOLVERS_PREFIX + name)
        self.name = name
        self._settings = SETTINGS.get(name, {})

    def __call__(self, key: int, qp: LevelQP) -> Outcome:
        A, b, index = qp.one_sided()
        if qp.E.shape[0] == 0 and b.size == 0:
            # no constraint at all: qpsolvers would hand it to SciPy's LSQR (1e-6 relative at its defaults)
            x = np.asarray(np.linalg.lstsq(qp.H, -qp.f, rcond=None)[0], dtype=float)
            return Outcome(x, "ok", "unconstrained (least squares)", np.zeros(qp.n + qp.G.shape[0]))
        eps = tikhonov_shift(qp.H) if self.name in STRICTLY_CONVEX else 0.0
        H = qp.H + eps * np.eye(qp.n) if eps > 0.0 else qp.H
        out = self._solve(qp, H, qp.f, A, b, index)
        if eps > 0.0 and out.x is not None:  # centred on the first answer: bias O(eps^2)
            out = self._solve(qp, H, qp.f - eps * out.x, A, b, index)
        return out

    def forget(self, key: int) -> bool:
        return False  # nothing kept between calls

    def _solve(self, qp: LevelQP, H: Array, f: Array, A: Array, b: Array, index: Any) -> Outcome:
        n_eq = qp.E.shape[0]
        problem = self._qpsolvers.Problem(
            H, f, A if b.size else None, b if b.size else None, qp.E if n_eq else None, qp.d if n_eq else None
        )
        try:
            with warnings.catch_warnings():  # qpsolvers warns on every failure: the outcome says it
                warnings.simplefilter("ignore")
                solution = self._qpsolvers.solve_problem(problem, self.name, **self._settings)
        except Exception as exc:  # the solver's own errors are numerical trouble, not ours
            return Outcome(None, "failed", f"{type(exc).__name__}: {exc}")
        code = _code(solution)
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            infeasible = "infeasible" in code.lower() and "dual" not in code.lower()
            return Outcome(None, "infeasible" if infeasible else "failed", code)
        multipliers = None
        if solution.z is not None and len(solution.z) == b.size:
            multipliers = np.zeros(qp.n + qp.G.shape[0])
            np.maximum.at(multipliers, index, np.abs(np.asarray(solution.z)))
        return Outcome(np.array(solution.x, dtype=float), "ok", code, multipliers)


def _code(solution: Any) -> str:
    """``"found=False (PrimalInfeasible)"``: whether qpsolvers found a solution, and the solver's
    status where its extras hold one."""
    extras = solution.extras or {}
    status = extras.get("status", getattr(extras.get("info"), "status", None))
    return f"found={bool(solution.found)}" + (f" ({getattr(status, 'name', status)})" if status is not None else "")


def describe(name: str) -> str:
    """What ``qpsolvers:NAME`` is, in one line (``qpucm solvers``)."""
    tolerances = "qpucm's tolerances" if name in SETTINGS else "its own default settings"
    return f"cascade of one QP per level, {name} through qpsolvers ({tolerances})"
