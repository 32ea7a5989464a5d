"""Which tasks are stacked, in which order: the phases and regions of section 5.2.

Written once and used by every backend.
"""

from __future__ import annotations

from typing import Literal

Phase = Literal["outside", "inside", "done"]
Mode = Literal["rcm", "ucm"]
#: UCM regions by ``||d_rcm||``: free (<= d_min), safe (< d_cri), critical (>= d_cri).
Region = Literal["-", "free", "safe", "critical"]


def region_of(d_norm: float, d_min: float, d_cri: float) -> Region:
    """The UCM region of a lateral distance ``||d_rcm||`` [m]."""
    if d_norm <= d_min:
        return "free"
    if d_norm < d_cri:
        return "safe"
    return "critical"


def task_stack(phase: Phase, mode: Mode, region: Region) -> tuple[str, ...]:
    """Task names in priority order (highest first).

    - outside: alignment, then approach of the tip to the incision point (eq 46);
    - inside, RCM: alignment, then path following (eq 47);
    - inside, UCM, free or safe region: path following, then the weighted
      alignment (eq 48; in the free region its weight is 0);
    - inside, UCM, critical region: alignment first, path following second
      (eq 49 with ``alpha_obs = 1``, i.e. the RCM behaviour of eq 47);
    - done: nothing (zero twist).
    """
    if phase == "outside":
        return ("rcm", "approach")
    if phase == "done":
        return ()
    if mode == "rcm" or region == "critical":
        return ("rcm", "path_following")
    return ("path_following", "ucm")
