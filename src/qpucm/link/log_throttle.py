"""Log lines throttled by kind, so that a flood of a client's faults cannot grow the server's log without bound."""

from __future__ import annotations

import logging
import time
from typing import Any

__all__ = ["LogThrottle"]

#: [s] between two log lines of the same kind (the rest are counted)
LOG_INTERVAL = 1.0


class LogThrottle:
    """Log lines by kind: the first of a kind at once, then at most one line per ``interval`` [s]
    that counts the ones not logged, so that a flood of faults cannot grow the log without bound."""

    def __init__(self, logger: logging.Logger, interval: float = LOG_INTERVAL) -> None:
        self.log = logger
        self.interval = interval
        self._open: dict[str, list[Any]] = {}  # kind -> [window end [s, monotonic], suppressed, last line, level]

    def __call__(self, kind: str, level: int, line: str) -> None:
        """Log ``line`` unless a line of ``kind`` was logged less than ``interval`` ago."""
        window = self._open.get(kind)
        if window is None:
            self.log.log(level, "%s", line)
            self._open[kind] = [time.monotonic() + self.interval, 0, "", level]
        else:
            window[1] += 1
            window[2] = line

    def flush(self, force: bool = False) -> None:
        """Close the windows that have ended (all if ``force``): log what they suppressed."""
        now = time.monotonic()
        for kind, (until, suppressed, last, level) in list(self._open.items()):
            if not force and now < until:
                continue
            if suppressed:
                elapsed = now - (until - self.interval)
                times = "time" if suppressed == 1 else "times"
                self.log.log(level, "%s repeated %d %s in %.1f s; the last: %s", kind, suppressed, times, elapsed, last)
                self._open[kind] = [now + self.interval, 0, "", level]
            else:
                del self._open[kind]
