"""Soak test of the robot link (not part of the test suite): README, "Robot link", soak.

A ``qpucm serve-sim`` subprocess integrates at 1 kHz and publishes states at 200 Hz; this
process commands it at 100 Hz over loopback (a slow 2 mm/s oscillation, so the robot stays put
on average) for ``--duration`` seconds. Every ``--report-every`` seconds it prints the control
ticks that missed their period, the commands whose deadline passed (the server's "expired",
"watchdog" and "stale" stops), the server's late integration ticks, and both processes' resident
memory. Both must stay flat.

Run: python scripts/soak_link.py [--duration 600] [--report-every 60]
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

import pinocchio as pin

from qpucm.link import protocol as P
from qpucm.link.client import LinkClient

DT = 0.01


def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="[s] (default 600)")
    ap.add_argument("--report-every", type=float, default=60.0, help="[s] (default 60)")
    args = ap.parse_args()

    script = pathlib.Path(sys.executable).with_name("qpucm")
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "qpucm"]
    log_path = pathlib.Path(tempfile.mkdtemp()) / "serve-sim.log"
    log = open(log_path, "w", encoding="utf-8")  # noqa: SIM115
    server = subprocess.Popen([*cmd, "serve-sim", "--port", "0", "--rate", "1000", "--state-rate", "200"], stderr=log)
    try:
        while not (m := re.search(r"listening on 127\.0\.0\.1:(\d+)", log_path.read_text())):
            time.sleep(0.1)
        port = int(m.group(1))
        hello = P.Hello(P.VERSION, "client", "none", dt=DT, start=P.pose_to_wire(pin.SE3.Identity()))
        link = LinkClient("127.0.0.1", port, hello)
        link.connect()
        print(f"# {' '.join(sys.argv)}: server pid {server.pid} on port {port}, log {log_path}")
        print("| t [s] | control ticks | missed periods | server stops (expired/watchdog/stale) | "
              "server ticks | server wake-ups > 1 ms late | server RSS [MB] | client RSS [MB] |")  # fmt: skip
        print("|---|---|---|---|---|---|---|---|")
        t0 = time.monotonic()
        next_tick, next_report = t0, t0 + args.report_every
        ticks = missed = seq = 0
        used = -1
        stops: dict[str, int] = {}
        last_reason = ""
        while time.monotonic() - t0 < args.duration:
            now = time.monotonic()
            if now > next_tick + DT:  # woke up more than one period late: this period was missed
                missed += 1
                next_tick = now
            time.sleep(max(0.0, next_tick - time.monotonic()))
            next_tick += DT
            state = link.latest_state(1.0, newer_than=used)
            used = state.seq
            if state.stopped and state.reason != last_reason and state.reason in ("expired", "watchdog", "stale"):
                stops[state.reason] = stops.get(state.reason, 0) + 1
            last_reason = state.reason if state.stopped else ""
            seq += 1
            ticks += 1
            v = 2e-3 * math.sin(2 * math.pi * (time.monotonic() - t0) / 10.0)
            link.send(P.Command(seq, state.seq, (v, 0.0, 0.0, 0.0, 0.0, 0.0), state.t + 5 * DT))
            if time.monotonic() >= next_report:
                next_report += args.report_every
                stats = re.findall(r"stats ticks=(\d+) late_ticks=(\d+)", log_path.read_text())
                s_ticks, s_late = stats[-1] if stats else ("-", "-")
                print(
                    f"| {time.monotonic() - t0:.0f} | {ticks} | {missed} | {sum(stops.values())} {dict(stops) or ''} | "
                    f"{s_ticks} | {s_late} | {rss_kb(server.pid) / 1024:.1f} | {rss_kb(os.getpid()) / 1024:.1f} |",
                    flush=True,
                )
        link.send(P.Stop("soak done"))
        link.close()
    finally:
        server.terminate()
        server.wait(10)
        log.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
