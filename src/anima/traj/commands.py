"""``anima traj train|eval|plot``: AgentFormer on the ETH/UCY leave-one-out scenes.

Heavy imports (torch, matplotlib) happen inside the command functions so ``anima --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

SCENE_CHOICES = ("eth", "hotel", "univ", "zara1", "zara2")
STAGE2_DEFAULTS = {"epochs": 2, "train_stride": 6, "lr_decay_every": 1}
"""Stage-2 schedule defaults (the sampler step decodes K = 20 samples, so it sees fewer windows)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.traj.config import ModelConfig, TrainConfig

    traj = subparsers.add_parser("traj", help="AgentFormer multi-agent trajectory forecasting (ETH/UCY)",
                                 epilog="example: anima traj eval --scene eth")
    sub = traj.add_subparsers(dest="traj_command", metavar="COMMAND")
    traj.set_defaults(func=lambda args: (traj.print_help(), 2)[1])

    p = sub.add_parser("train", help="train stage 1 (CVAE) or stage 2 (sampler) for one left-out scene",
                       epilog="example: anima traj train --scene eth --out runs/traj-eth")
    p.add_argument("--scene", required=True, choices=SCENE_CHOICES)
    p.add_argument("--out", type=Path, default=None, help="run folder [default: runs/traj-<scene>]")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    p.add_argument("--data", type=Path, default=None, help="eth_ucy folder [default: <data root>/eth_ucy]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_flags(p, TrainConfig, skip=("scene",))
    add_config_flags(p, ModelConfig, skip=("obs_len", "pred_len"))
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="minADE_K / minFDE_K on a scene's test windows",
                       epilog="example: anima traj eval --scene eth --samples 20")
    p.add_argument("--scene", required=True, choices=SCENE_CHOICES)
    p.add_argument("--run", type=Path, default=None, help="run folder or checkpoint [default: shipped one]")
    p.add_argument("--model", choices=("agentformer", "cv"), default="agentformer",
                   help="agentformer, or cv = constant-velocity baseline")
    p.add_argument("--samples", type=int, default=20, help="K, samples per agent")
    p.add_argument("--split", choices=("test", "val", "train"), default="test")
    p.add_argument("--data", type=Path, default=None,
                   help="score other data in the same format: DIR/<split>/*.txt if that folder exists, else DIR/*.txt")
    p.add_argument("--seed", type=int, default=0, help="seed of the latent noise")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_eval)

    p = sub.add_parser("plot", help="past, ground truth and K samples of a few test windows",
                       epilog="example: anima traj plot --scene eth -o eth.png")
    p.add_argument("--scene", required=True, choices=SCENE_CHOICES)
    p.add_argument("-o", "--output", type=Path, required=True, help="PNG path")
    p.add_argument("--run", type=Path, default=None, help="run folder or checkpoint [default: shipped one]")
    p.add_argument("--samples", type=int, default=20)
    p.add_argument("--windows", type=int, default=4, help="how many windows to draw")
    p.add_argument("--data", type=Path, default=None, help="plot DIR/test/*.txt if that folder exists, else DIR/*.txt")
    p.set_defaults(func=_plot)


def _train(args: argparse.Namespace) -> int:
    from anima.config import config_from_args
    from anima.traj.config import ModelConfig, TrainConfig
    from anima.traj.train import train

    stage = int(args.stage) if args.stage is not None else 1
    extra = {"scene": args.scene, **(STAGE2_DEFAULTS if stage == 2 else {})}
    cfg = config_from_args(TrainConfig, args, extra=extra)
    model_cfg = config_from_args(ModelConfig, args)
    out = args.out or Path("runs") / f"traj-{args.scene}"
    result = train(cfg, model_cfg, out, resume=args.resume, data_root=args.data, progress=not args.no_progress)
    print(f"stage {cfg.stage} done: {result.checkpoint} ({result.steps} steps, {result.elapsed_s:.0f} s training)")
    return 0


RUN_CHECKPOINTS = ("stage2_best.ckpt", "stage2.ckpt", "stage1_best.ckpt", "stage1.ckpt")
"""What a run folder resolves to, first found: its newest stage, at its best validation epoch when kept."""


def resolve_checkpoint(run: Path | None, scene: str) -> Path:
    """A run folder's model (:data:`RUN_CHECKPOINTS`), a checkpoint file, or the shipped checkpoint."""
    from anima.paths import PRETRAINED

    if run is None:
        path = PRETRAINED / "traj" / f"{scene}.ckpt"
        if not path.exists():
            raise FileNotFoundError(f"{path}: no shipped checkpoint for scene {scene}; train one and pass --run")
        return path
    if run.is_dir():
        for name in RUN_CHECKPOINTS:
            if (run / name).exists():
                return run / name
        raise FileNotFoundError(f"{run}: no stage1.ckpt or stage2.ckpt in this run folder")
    if not run.exists():
        raise FileNotFoundError(f"{run}: no such run folder or checkpoint")
    return run


def _windows(scene: str, split: str, data: Path | None):
    """The scene's split, or with ``--data DIR`` the files of ``DIR/<split>`` (when it exists) else of ``DIR``."""
    from anima.traj.data import load_folder, load_split

    if data is None:
        return load_split(scene, split)
    return load_folder(data / split if (data / split).is_dir() else data)


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.traj.inference import constant_velocity_forecaster, evaluate, load_forecast

    torch.set_num_threads(1)
    windows = _windows(args.scene, args.split, args.data)
    if args.model == "cv":
        forecaster, source = constant_velocity_forecaster, "constant velocity"
    else:
        ckpt = resolve_checkpoint(args.run, args.scene)
        forecaster = load_forecast(ckpt, seed=args.seed)
        source = str(ckpt)
    score = evaluate(forecaster, windows, k=args.samples)
    result = {
        "scene": args.scene,
        "ade": round(score.ade, 4),
        "fde": round(score.fde, 4),
        "samples": args.samples,
        "model": args.model,
        "checkpoint": source,
        "items": score.items,
        "windows": score.windows,
        "seconds_per_window": round(score.seconds_per_window, 5),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{args.scene}: minADE_{args.samples} {score.ade:.3f} m, minFDE_{args.samples} {score.fde:.3f} m "
              f"over {score.items} agents in {score.windows} windows ({source}; "
              f"{1000 * score.seconds_per_window:.1f} ms per window)")
    return 0


def _plot(args: argparse.Namespace) -> int:
    import torch

    from anima.traj.inference import load_forecast
    from anima.traj.viz import plot_windows

    torch.set_num_threads(1)
    windows = _windows(args.scene, "test", args.data)
    ckpt = resolve_checkpoint(args.run, args.scene)
    plot_windows(load_forecast(ckpt), windows, args.output, k=args.samples, count=args.windows,
                 title=f"AgentFormer, {args.scene} (test), K = {args.samples}")
    print(f"wrote {args.output}")
    return 0
