"""``qpucm serve-sim`` (a simulated robot behind the TCP link) and ``qpucm drive`` (a controller against it)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from ..errors import InvalidArgumentError
from ..replay import run_record
from ..tables import rows_for, table
from .options import load_scenario, robot_record, secret_of, sensor_of, simulate_options
from .outcome import exit_code, explain, path_bar, write_run


def serve_sim_command(args: argparse.Namespace) -> int:
    """``qpucm serve-sim``: serve a simulated robot on the TCP link until SIGTERM or Ctrl-C."""
    from ..link.server import SimServer

    if not 0 <= args.port <= 65535:
        raise InvalidArgumentError("--port", "an integer in 0 .. 65535", args.port)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    secret = secret_of(args.secret_file)
    if args.host not in ("127.0.0.1", "localhost", "::1") and secret is None:
        logging.getLogger("qpucm.serve-sim").warning("binding %s without a shared secret", args.host)
    server = SimServer(
        args.robot,
        host=args.host,
        port=args.port,
        rate=args.rate,
        state_rate=args.state_rate,
        watchdog=args.watchdog,
        lockstep=args.lockstep,
        secret=secret,
        max_linear_speed=args.max_linear_speed,
        max_angular_speed=args.max_angular_speed,
    )
    signal.signal(signal.SIGTERM, lambda *_: server.stop_serving())
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def drive_command(args: argparse.Namespace) -> int:
    """``qpucm drive``: run a scenario's controller against a robot server, and write the run folder."""
    from ..link.client import drive

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    sc, defaults, overrides = load_scenario(args.scenario, args)
    options = simulate_options(args, defaults, sc)
    sensor, secret = sensor_of(args), secret_of(args.secret_file)
    with path_bar(sc, f"{sc.name} over {args.host}:{args.port}") as progress:
        r = drive(
            sc,
            args.host,
            args.port,
            sensor=sensor,
            secret=secret,
            deadline_periods=args.deadline_periods,
            reconnect_timeout=args.reconnect_timeout,
            progress=progress,
            **options,
        )
    record = run_record(args.scenario, overrides, options["backend"], robot_record(args, defaults))
    written = write_run(r, args.out, record)
    paper = sc.paper
    print(f"\n{sc.name} over the link: ours / paper ({paper.source if paper else 'no paper figures'})")
    print(table(rows_for([r])))
    print("\nwrote " + ", ".join(str(p) for p in written))
    explain({f"{sc.name} over the link": r})
    return exit_code([r])
