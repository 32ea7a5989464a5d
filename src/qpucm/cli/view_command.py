"""``qpucm view``: the 3D replay of a run folder, live or as one HTML file."""

from __future__ import annotations

import argparse
import pathlib
import signal
import sys

from ..errors import InvalidArgumentError


def run_dirs(folder: pathlib.Path) -> list[pathlib.Path]:
    """The run folders (holding ``run.json``) that ``folder`` is or holds, sorted."""
    if (folder / "run.json").is_file():
        return [folder]
    return sorted(p.parent for p in folder.rglob("run.json")) if folder.is_dir() else []


def view_command(args: argparse.Namespace) -> int:
    """``qpucm view``: replay the one run folder ``RUN_DIR`` is or holds, live or into ``--html``."""
    from ..replay import replay

    found = run_dirs(args.run_dir)
    if not found:
        raise InvalidArgumentError(
            "RUN_DIR",
            "a folder written by 'qpucm run' or 'qpucm drive' (with run.json), or one above it",
            str(args.run_dir),
        )
    if len(found) > 1:
        shown = ", ".join(str(p) for p in found[:8]) + (", ..." if len(found) > 8 else "")
        raise InvalidArgumentError("RUN_DIR", f"one run folder ({args.run_dir} holds {len(found)}: give one)", shown)
    (run_dir,) = found
    live = args.open or args.html is None
    vis = replay(run_dir, html=args.html, open_browser=args.open)
    if args.html is not None:
        print(f"wrote {args.html}: the replay of {run_dir}, a self-contained file to open in a browser")
    if live:  # the viewer's server lives as long as this process: say where it is only while it serves
        print(f"live replay of {run_dir} at {vis.url()} (press Enter or Ctrl-C to stop it)", flush=True)
        _serve_until_stopped()
    return 0


def _serve_until_stopped() -> None:
    """Wait for Enter on a terminal, else for Ctrl-C or SIGTERM."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        if sys.stdin is not None and sys.stdin.isatty():
            input()
        else:
            signal.pause() if hasattr(signal, "pause") else input()
    except (KeyboardInterrupt, EOFError):
        pass
