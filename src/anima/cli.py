"""The ``anima`` command. Each capability registers its own subcommands; this file only dispatches.

A command module exposes ``register(subparsers)`` which adds its parsers and sets ``func`` on each; it
imports heavy libraries (torch, mujoco) inside the functions it sets, so ``anima --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from anima.errors import CheckpointError, ConfigError, MalformedFileError

COMMAND_MODULES = (
    "anima.motion.commands",  # info, replay
    "anima.imitate.commands",  # imitate, evaluate, render, plot, pretrained
    "anima.track.commands",  # track train/eval/render
    "anima.forecast.commands",  # forecast train/eval/sample
    "anima.synthesize.commands",  # synthesize train/eval/splits
    "anima.traj.commands",  # traj train/eval/plot
    "anima.design.commands",  # design train/evaluate/render/export
    "anima.glamr.commands",  # glamr make-data/train/eval/run
    "anima.perceive.commands",  # perceive train/eval/cameras/run
    "anima.ego.commands",  # ego render/train/eval/run
    "anima.sweep.commands",  # sweep (Ray)
    "anima.datasets.commands",  # data list/fetch
    "anima.view.commands",  # view
)


def build_parser() -> argparse.ArgumentParser:
    from importlib.metadata import version

    parser = argparse.ArgumentParser(prog="anima", description="anima: simulate, perceive and generate human behavior",
                                     epilog="example: anima render walk -o walk.mp4; anima data list; anima view walk")
    parser.add_argument("--version", action="version", version=f"anima {version('anima')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):  # capability not built yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except (MalformedFileError, ConfigError, CheckpointError, FileNotFoundError) as exc:
        print(f"anima: error: {exc}", file=sys.stderr)
        return 1
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
