"""Whether a run is lost or stalled, so the controller can stop it safely and say why.

- **Lost**: inside the incision, ``||d_rcm||`` or the RCM angle is beyond any value a run reaches
  (a pose jump of a metre, a camera glitch). That step is a "fault" with a zero command.
- **Stalled**: for the scenario's ``stall_time``, the tool tip has neither come closer to the
  incision (outside) nor moved on along the path (inside): a tool entering across the incision,
  a constraint that binds for good, a lost state that persists. The run stops: every step from
  then on (until :meth:`RunWatch.reset`) is "stalled" with a zero command.
"""

from __future__ import annotations

import math

from .command import StepErrors
from .phases import Phase
from .scenario import Scenario

PROGRESS_STEP = 1e-4
"""Progress [m] that counts: the path's arc length growing by this much (at the paper's slowest tissue
speed, 2 mm/s, in 0.05 s), or the approach error falling by this much or by :data:`APPROACH_SHARE`."""

APPROACH_SHARE = 0.1
"""The approach error's fall, as a share of itself, that counts as progress: the approach converges
exponentially (``e_app(t) = e_app(0) exp(-gamma t)``), so its last tenths of a millimetre take seconds;
with ``gamma`` >= 0.1 / s it falls by this share within one second."""


class RunWatch:
    """The lost and stalled checks of one run of ``scenario`` (its ``lost_distance``, ``lost_angle``,
    ``stall_time`` and ``dt``)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.reset()

    def reset(self) -> None:
        """A new run: progress starts afresh."""
        self._phase = ""
        self._best = math.inf  # outside: the smallest approach error; inside: minus the largest arc length
        self.idle = 0.0  #: control time since the last progress [s]
        self.stalled = ""  #: why the run stalled ("" while it has not)
        self._lost = ""  # why this step's state is lost

    def lost(self, phase: Phase, d_norm: float, angle: float) -> str:
        """Why the state is lost ("" if it is not), from ``||d_rcm||`` [m] and the RCM angle [rad]."""
        sc = self.scenario
        if phase != "inside" or (d_norm <= sc.lost_distance and angle <= sc.lost_angle):
            self._lost = ""
        else:
            self._lost = (
                f"lost: ||d_rcm|| {1e3 * d_norm:.4g} mm, RCM angle {math.degrees(angle):.3g} deg, beyond "
                f"{1e3 * sc.lost_distance:.4g} mm or {math.degrees(sc.lost_angle):.3g} deg "
                "(a state jump?): zero command"
            )
        return self._lost

    def update(self, phase: Phase, errors: StepErrors) -> str:
        """Record a step in ``phase`` with its ``errors``; returns why the run stalled ("" if it has not)."""
        if self.stalled or phase == "done":
            return self.stalled
        outside = phase == "outside"
        value = errors.e_app if outside else -errors.progress
        step = min(PROGRESS_STEP, APPROACH_SHARE * self._best) if outside else PROGRESS_STEP
        if phase != self._phase or value <= self._best - step:
            self._phase, self._best, self.idle = phase, value, 0.0
            return ""
        self.idle += self.scenario.dt
        if self.idle >= self.scenario.stall_time - 0.5 * self.scenario.dt:
            lost = f"; {self._lost}" if self._lost else ""
            self.stalled = f"stalled: no progress for {self.idle:.3g} s ({self._where(phase, errors)}){lost}"
        return self.stalled

    def _where(self, phase: Phase, errors: StepErrors) -> str:
        if phase == "outside":
            return f"outside, the tip {1e3 * errors.e_app:.4g} mm from the incision"
        return f"inside, at {1e3 * errors.progress:.4g} of {1e3 * self.scenario.path.length:.4g} mm of the path"
