"""``python -m anima.traj train|eval|plot``: the ``anima traj`` commands without the rest of the CLI."""

from __future__ import annotations

import argparse
import sys

from anima.errors import CheckpointError, ConfigError, MalformedFileError
from anima.traj.commands import register


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m anima.traj")
    register(parser.add_subparsers(dest="command", metavar="COMMAND"))
    args = parser.parse_args(["traj", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args) or 0)
    except (MalformedFileError, ConfigError, CheckpointError, FileNotFoundError) as exc:
        print(f"anima: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
