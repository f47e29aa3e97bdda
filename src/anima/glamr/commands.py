"""``anima glamr make-data | train | eval | run``: global human motion from a moving camera (thesis ch. 6).

Only parsing lives here; torch and the models are imported inside the command functions.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _make_data(args: argparse.Namespace) -> int:
    from anima.config import config_from_args
    from anima.glamr.benchmark import make_dataset
    from anima.glamr.config import BenchmarkConfig

    cfg = config_from_args(BenchmarkConfig, args)
    written = make_dataset(args.clips, args.out, seed=args.seed, cfg=cfg)
    print(f"wrote {len(written)} sequences to {args.out} (schema and counts in {Path(args.out) / 'index.json'})")
    return 0


def _train(args: argparse.Namespace) -> int:
    from anima.config import run_config_from_args
    from anima.glamr.config import TrainConfig
    from anima.glamr.train import train

    cfg = run_config_from_args(TrainConfig, args, Path(args.out) / "config.json")
    print(f"glamr train: {cfg} -> {args.out}", flush=True)

    def progress(rec: dict) -> None:
        terms = " ".join(f"{k} {v:.4g}" for k, v in rec.items() if isinstance(v, float))
        print(f"{rec['model']} step {rec['step']}: {terms}", flush=True)

    payloads = train(cfg, args.data, args.out, resume=args.resume, progress=progress, only=tuple(args.models or ()))
    for name, p in payloads.items():
        print(f"{name}: {p['step']} steps, {p['seconds']:.0f} s, best validation loss {p['best_val']:.4g}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.config import config_from_args
    from anima.glamr.benchmark import load_split
    from anima.glamr.config import OptimConfig
    from anima.glamr.evaluate import evaluate
    from anima.glamr.pipeline import Models

    torch.set_num_threads(args.threads)
    seqs = load_split(args.data)
    if args.split == "val":
        from anima.glamr.train import split_train_val

        seqs = split_train_val(seqs, args.val_every)[1]
    needs_models = args.model.startswith("glamr") or args.model == "convae"
    models = Models.load(args.run) if needs_models else None
    optim = config_from_args(OptimConfig, args)
    res = evaluate(seqs, args.model, models, samples=args.samples, seed=args.seed, optim=optim,
                   progress=args.progress)
    seconds_of_video = res.frames / seqs[0].fps
    out = {**res.metrics, "windows": res.windows, "model": args.model, "samples": args.samples,
           "sequences": len(seqs), "frames": res.frames,
           "run_seconds_per_10s_video": 10.0 * res.seconds / seconds_of_video}
    if args.per_sequence:
        out["per_sequence"] = res.per_sequence
    if args.json:
        print(json.dumps(out))
    else:
        for key, val in out.items():
            print(f"  {key:28s} {val:.1f}" if isinstance(val, float) else f"  {key:28s} {val}")
    return 0


def _run(args: argparse.Namespace) -> int:
    import torch

    from anima.glamr.benchmark import load_sequence
    from anima.glamr.pipeline import Models, run_method
    from anima.glamr.viz import write_sequence_video

    torch.set_num_threads(args.threads)
    seq = load_sequence(args.sequence)
    models = Models.load(args.run) if args.model.startswith("glamr") or args.model == "convae" else None
    res = run_method(seq, args.model, models, samples=1, seed=args.seed, progress=True)
    write_sequence_video(args.output, seq, res, title=f"{seq.name}: {args.model}")
    print(f"wrote {args.output}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.glamr.config import METHODS, MODEL_SHARES, BenchmarkConfig, OptimConfig, TrainConfig

    top = subparsers.add_parser("glamr", help="global human motion from a moving camera through occlusions")
    sub = top.add_subparsers(dest="glamr_command", metavar="ACTION")
    top.set_defaults(func=lambda a: (top.print_help(), 2)[1])

    p = sub.add_parser("make-data", help="mocap clips -> dynamic-camera benchmark sequences (npz)")
    p.add_argument("--clips", nargs="+", required=True, help="clip list files (one path per line), folders or clips")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0)
    add_config_flags(p, BenchmarkConfig)
    p.set_defaults(func=_make_data)

    p = sub.add_parser("train", help="train the infiller, the ConvAE and both trajectory predictors")
    p.add_argument("--data", required=True, help="folder of training sequences (make-data on the train split)")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly")
    p.add_argument("--models", nargs="+", choices=tuple(MODEL_SHARES), default=None,
                   help="train only these networks (separate processes can train the others)")
    add_config_flags(p, TrainConfig)
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="G-MPJPE, PA-MPJPE (visible / occluded, best of N), accel on 10 s windows")
    p.add_argument("--data", required=True, help="folder of sequences")
    p.add_argument("--run", default=None, help="run directory (default: the shipped models)")
    p.add_argument("--model", default="glamr", choices=METHODS)
    p.add_argument("--split", choices=("all", "val"), default="all",
                   help="val: only the validation clips held out of a training folder (make choices there)")
    p.add_argument("--val-every", type=int, default=10, help="the training run's val_every (with --split val)")
    p.add_argument("--samples", type=int, default=1, help="N samples (best of N on occluded frames)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--per-sequence", action="store_true", help="also give each sequence's metrics")
    p.add_argument("--progress", action="store_true", help="progress bar of each optimization")
    add_config_flags(p, OptimConfig)
    p.set_defaults(func=_eval)

    p = sub.add_parser("run", help="one sequence: world view beside camera view, hidden frames marked")
    p.add_argument("sequence", help="a sequence .npz from make-data")
    p.add_argument("-o", "--output", required=True, help="output .mp4")
    p.add_argument("--run", default=None, help="run directory (default: the shipped models)")
    p.add_argument("--model", default="glamr", choices=METHODS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.set_defaults(func=_run)
