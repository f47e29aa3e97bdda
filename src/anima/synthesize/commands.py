"""``anima synthesize train | eval | splits``: the kinematic policy kappa and its baselines (part 1).

Only parsing lives here; torch and the models are imported inside the command functions.
``python3 -m anima.synthesize.commands ACTION ...`` runs the same group without the ``anima`` dispatcher.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _train(args: argparse.Namespace) -> int:
    from anima.config import config_from_args
    from anima.synthesize.config import TrainConfig
    from anima.synthesize.train import train

    extra = {}
    if args.resume:
        saved = Path(args.out) / "config.json"
        if saved.is_file():  # continue with the run's own settings unless a flag overrides one
            extra = json.loads(saved.read_text())
    cfg = config_from_args(TrainConfig, args, extra=extra)
    print(f"synthesize train: {cfg} -> {args.out}", flush=True)

    def progress(rec: dict) -> None:
        print(f"step {rec['step']} [{rec['cpu_seconds']:.0f} CPU s] loss {rec['loss']:.4g} "
              f"val MAE {rec['val_mae']:.3f} FAE {rec['val_fae']:.3f} APD {rec['val_apd']:.3f}", flush=True)

    result = train(cfg, args.out, resume=args.resume, progress=progress)
    print(f"done: {result.steps} steps, {result.cpu_seconds:.0f} CPU s, best validation MAE "
          f"{result.best_val_mae:.3f} -> {Path(args.out) / 'best.pt'}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.errors import ConfigError
    from anima.synthesize.checkpoints import Predictor, shipped_path
    from anima.synthesize.data import load_protocol
    from anima.synthesize.evaluate import SAMPLES, score_windows
    from anima.synthesize.models import MODELS

    torch.set_num_threads(args.threads)
    chosen = {name: shipped_path(args.protocol, name) for name in MODELS}
    for run in args.runs:  # a given run replaces the shipped model of its kind
        predictor = Predictor.load(run)
        if predictor.protocol != args.protocol:
            raise ConfigError(f"{run} was trained for protocol {predictor.protocol}, not {args.protocol}")
        chosen[predictor.name] = Path(run)
    data = load_protocol(args.protocol)
    windows = data.test_windows if args.split == "test" else data.val_windows
    results = {}
    for name, where in chosen.items():
        if Path(where).exists():
            results[name] = score_windows(Predictor.load(where), windows, samples=SAMPLES, seed=args.seed)
    if not results:
        raise FileNotFoundError(f"no {args.protocol} model found (shipped or given)")
    if args.json:
        print(json.dumps(results))
        return 0
    print(f"protocol {args.protocol}, {len(windows)} {args.split} windows, {SAMPLES} samples for kappa, "
          "joint angles (rad), 2 s horizon")
    for name, scores in results.items():
        print(f"  {name:7s} MAE {scores['mae']:.3f}  FAE {scores['fae']:.3f}  APD {scores['apd']:.3f}"
              f"  ({chosen[name]})")
    return 0


def _splits(args: argparse.Namespace) -> int:
    from anima.synthesize.data import EVAL_STRIDE, load_protocol, window_count

    data = load_protocol(args.protocol)
    print(f"protocol {args.protocol}: features {len(data.names)} ({', '.join(data.names[:6])}, 32 hinges)")
    for role, clips in data.clips.items():
        usable = {c.name for c in clips if window_count(len(c.features) + 1, 1)}
        frames = sum(len(c.features) + 1 for c in clips)
        windows = len(data.train_seqs) if role == "train" else sum(
            window_count(len(c.features) + 1, EVAL_STRIDE) for c in clips)
        unit = "clips long enough to train on" if role == "train" else f"windows every {EVAL_STRIDE} frames"
        print(f"{role}: {len(clips)} clips, {frames} frames at 30 Hz; {len(usable)} usable, {windows} {unit}")
        print("  " + " ".join(c.name + ("" if c.name in usable else "*") for c in clips))
    print("(* shorter than one 91-frame window: unused)")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.synthesize.config import TrainConfig

    top = subparsers.add_parser("synthesize", help="dual-policy motion synthesis: kinematic policy and baselines",
                                epilog="example: anima synthesize eval --protocol mix --json")
    sub = top.add_subparsers(dest="synthesize_command", metavar="ACTION")
    top.set_defaults(func=lambda a: (top.print_help(), 2)[1])

    p = sub.add_parser("train", help="train kappa (CVAE), erd or aclstm on a protocol's training clips",
                       epilog="example: anima synthesize train --protocol mix --model kappa --out runs/mix-kappa "
                              "--minutes 5")
    add_config_flags(p, TrainConfig)
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly from its checkpoint")
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="MAE / FAE (10 samples averaged) and APD of every kinematic model",
                       epilog="example: anima synthesize eval --protocol cross --json")
    p.add_argument("runs", nargs="*", default=[], help="run dirs or checkpoints replacing the shipped ones")
    p.add_argument("--protocol", choices=("mix", "cross"), default="mix")
    p.add_argument("--split", choices=("test", "val"), default="test",
                   help="val: the validation windows carved out of the training clips")
    p.add_argument("--seed", type=int, default=0, help="seed of kappa's latents")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true", help="print one object keyed by method")
    p.set_defaults(func=_eval)

    p = sub.add_parser("splits", help="which clips train, validate and test under a protocol",
                       epilog="example: anima synthesize splits --protocol cross")
    p.add_argument("--protocol", choices=("mix", "cross"), default="mix")
    p.set_defaults(func=_splits)


def main(argv: list[str] | None = None) -> int:
    """``anima synthesize ...`` on its own (``argv`` without the leading ``synthesize``), same error handling."""
    from anima.errors import CheckpointError, ConfigError, MalformedFileError

    parser = argparse.ArgumentParser(prog="python3 -m anima.synthesize.commands")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["synthesize", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args) or 0)
    except (MalformedFileError, ConfigError, CheckpointError, FileNotFoundError) as exc:
        print(f"anima synthesize: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
