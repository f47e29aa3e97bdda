"""``anima synthesize [RUN] --minutes M -o OUT.mp4`` (endless dual-policy synthesis) and ``anima synthesize
train | train-control | eval | splits`` (kappa and its baselines, the tracker fine-tuned in the dual loop,
the tracked rows).

Only parsing lives here; torch and the models are imported inside the command functions.
``python3 -m anima.synthesize.commands ...`` runs the same group without the ``anima`` dispatcher.
"""

from __future__ import annotations

import argparse
import json
import math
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


def _train_control(args: argparse.Namespace) -> int:
    from anima.config import config_from_args
    from anima.synthesize.config import ControlConfig
    from anima.synthesize.control import BEST_FILE, load_run_config, train_control

    extra = load_run_config(args.out) if args.resume else {}  # the run's own settings unless a flag overrides
    cfg = config_from_args(ControlConfig, args, extra=extra)
    print(f"synthesize train-control: {cfg} -> {args.out}", flush=True)

    def progress(rec: dict) -> None:
        print(f"it {rec['iteration']} [{rec['cpu_seconds']:.0f} CPU s] val resets/motion "
              f"{rec['resets_per_motion']:.3f} MAE {rec['mae']:.3f} FAE {rec['fae']:.3f} "
              f"(train return {rec['train_return'] or math.nan:.1f}, segments {rec['train_segments'] or math.nan:.2f})",
              flush=True)

    result = train_control(cfg, args.out, resume=args.resume, progress=progress)
    print(f"done: {result.state.iteration} iterations, {result.state.env_steps:,} steps -> "
          f"{Path(args.out) / BEST_FILE} (the validation-picked tracker)")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.errors import ConfigError
    from anima.synthesize.checkpoints import Predictor, default_tracker, shipped_path
    from anima.synthesize.data import load_protocol
    from anima.synthesize.evaluate import SAMPLES, score_windows, spread_subset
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
    total = len(windows)
    if args.windows:  # evenly spaced by position in the split, never chosen by their scores
        windows = spread_subset(windows, args.windows)
    results = {}
    for name, where in chosen.items():
        if Path(where).exists():
            results[name] = score_windows(Predictor.load(where), windows, samples=SAMPLES, seed=args.seed)
    if not results:
        raise FileNotFoundError(f"no {args.protocol} model found (shipped or given)")
    if args.physics:
        tracker = default_tracker(args.protocol, args.tracker)
        results.update(_tracked_rows(Path(chosen["kappa"]), tracker, windows, args.seed))
    if args.json:
        print(json.dumps(results))
        return 0
    print(f"protocol {args.protocol}, {len(windows)} of {total} {args.split} windows, {SAMPLES} samples for kappa "
          f"and the tracked rows, joint angles (rad), 2 s horizon")
    for name, scores in results.items():
        tracked = f"  resets {scores['resets']:.0f} in {scores['tracked']:.0f} tracked" if "resets" in scores else ""
        print(f"  {name:11s} MAE {scores['mae']:.3f}  FAE {scores['fae']:.3f}  APD {scores['apd']:.3f}"
              f"  ({chosen.get(name, f'kappa + {tracker}')}){tracked}")
    return 0


def _tracked_rows(kappa: Path, tracker: str, windows, seed: int) -> dict[str, dict[str, float]]:
    """The ``anima``, ``no_resforce`` and ``no_addact`` rows: kappa's samples followed by the tracker."""
    from anima.synthesize.checkpoints import Predictor
    from anima.synthesize.evaluate import SAMPLES
    from anima.synthesize.physics import score_tracked
    from anima.track.runs import load_tracker

    if not kappa.exists():
        raise FileNotFoundError(f"{kappa}: no kappa model for the tracked rows")
    cfg, policy, _ = load_tracker(tracker)
    return score_tracked(Predictor.load(kappa), policy, cfg.env_config(), windows, SAMPLES, seed)


def _synthesize(args: argparse.Namespace) -> int:
    import torch

    from anima.config import config_from_args
    from anima.errors import ConfigError
    from anima.synthesize.checkpoints import Predictor, default_tracker, shipped_path
    from anima.synthesize.config import SynthesisConfig
    from anima.synthesize.data import FPS, FUTURE, HUMANOID
    from anima.synthesize.endless import clip_qpos, render_synthesis, start_frames, summary, synthesize
    from anima.track.runs import load_tracker

    cfg = config_from_args(SynthesisConfig, args)
    torch.set_num_threads(1)
    predictor = Predictor.load(args.run or shipped_path(cfg.protocol, "kappa"))
    if predictor.name != "kappa":
        raise ConfigError(f"{args.run}: endless synthesis needs a kappa model, not {predictor.name}")
    tracker = default_tracker(cfg.protocol, cfg.tracker)
    track_cfg, policy, _ = load_tracker(tracker)
    env_cfg = track_cfg.env_config()
    if env_cfg.humanoid != HUMANOID:
        raise ConfigError(f"{tracker}: the tracker drives {env_cfg.humanoid}, kappa's segments are {HUMANOID}")
    clip = clip_qpos(cfg.start)
    segments = math.ceil(cfg.minutes * 60.0 * FPS / FUTURE)
    result = synthesize(predictor, policy, env_cfg, start_frames(clip, cfg.seed), segments, cfg.seed, cfg.retries,
                        recover_from=clip if cfg.recovery == "mocap" else None)
    stats = summary(result)
    if args.out:
        render_synthesis(result, args.out, f"seed {cfg.seed}", args.camera, cfg.width, cfg.height, args.shadows)
    if args.json:
        print(json.dumps(stats))
    else:
        print(f"{stats['sim_minutes']:.2f} simulated minutes, {stats['segments']} segments, {stats['falls']} falls, "
              f"foot sliding {stats['foot_sliding_mm']:.1f} mm/frame, residual force "
              f"{stats['residual_force_n']:.1f} N, {stats['rejected']} proposals rejected"
              + (f" -> {args.out}" if args.out else ""))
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


SYNTHESIZE = "synthesize"  # the hidden parser of ``anima synthesize RUN ...`` (endless synthesis from RUN)


class _AnyName(dict):
    """The subcommand choices, where any other first word is accepted (it is the RUN of endless synthesis)."""

    def __contains__(self, name: object) -> bool:
        return True


class _ActionOrRun(argparse._SubParsersAction):
    """``anima synthesize train|eval|splits ...`` as usual; ``anima synthesize RUN ...`` goes to endless
    synthesis with ``RUN`` as its kappa (argparse alone cannot have an optional positional before actions)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.choices = _AnyName(self._name_parser_map)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if values[0] not in self._name_parser_map or values[0] == SYNTHESIZE:
            values = [SYNTHESIZE, *values]
        super().__call__(parser, namespace, values, option_string)


def _add_synthesis_flags(parser: argparse.ArgumentParser) -> None:
    from anima.config import add_config_flags
    from anima.render import add_camera_flags
    from anima.synthesize.config import SynthesisConfig

    add_config_flags(parser, SynthesisConfig)
    add_camera_flags(parser)
    parser.set_defaults(camera="track", func=_synthesize, run=None)
    parser.add_argument("-o", "--out", default=None, help="MP4 of the humanoid and its generated reference")
    parser.add_argument("--json", action="store_true",
                        help="print sim_minutes, segments, falls, foot_sliding_mm, residual_force_n, rejected")


def register(subparsers: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.synthesize.config import ControlConfig, TrainConfig

    top = subparsers.add_parser(
        "synthesize", usage="anima synthesize [RUN] --minutes M [--seed S] [-o OUT.mp4] [--json] | ACTION ...",
        help="dual-policy motion synthesis: endless synthesis, kinematic policy, baselines, tracked rows",
        description="Endless synthesis: kappa (RUN, default the shipped mix model) proposes the next 2 s from "
                    "the last 1 s of the simulated motion and the shipped tracker follows it, forever.",
        epilog="examples: anima synthesize --minutes 1 -o walk_on.mp4; anima synthesize eval --protocol mix --json")
    _add_synthesis_flags(top)
    sub = top.add_subparsers(dest="synthesize_command", metavar="ACTION", action=_ActionOrRun)
    p = sub.add_parser(SYNTHESIZE, prog="anima synthesize RUN")  # no help: not listed, reached through RUN
    p.add_argument("run", help="kappa run folder or checkpoint")
    _add_synthesis_flags(p)

    p = sub.add_parser("train", help="train kappa (CVAE), erd or aclstm on a protocol's training clips",
                       epilog="example: anima synthesize train --protocol mix --model kappa --out runs/mix-kappa "
                              "--minutes 5")
    add_config_flags(p, TrainConfig)
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly from its checkpoint")
    p.set_defaults(func=_train)

    p = sub.add_parser("train-control", help="fine-tune the tracker with PPO on kappa's own segments (5 per "
                                             "episode), picked on the validation windows",
                       epilog="example: anima synthesize train-control --protocol mix --out runs/mix-control "
                              "--minutes 60; then --tracker runs/mix-control/best.pt for eval and synthesis")
    add_config_flags(p, ControlConfig)
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly from its checkpoint")
    p.set_defaults(func=_train_control)

    p = sub.add_parser("eval", help="MAE / FAE (10 samples averaged) and APD of every kinematic model and of "
                                    "kappa tracked in physics (anima, no_resforce, no_addact)",
                       epilog="example: anima synthesize eval --protocol cross --json")
    p.add_argument("runs", nargs="*", default=[], help="run dirs or checkpoints replacing the shipped ones")
    p.add_argument("--protocol", choices=("mix", "cross"), default="mix")
    p.add_argument("--split", choices=("test", "val"), default="test",
                   help="val: the validation windows carved out of the training clips")
    p.add_argument("--seed", type=int, default=0, help="seed of kappa's latents")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--windows", type=int, default=0,
                   help="score this many windows spread evenly over the split (0: all); the tracked rows cost "
                        "10 x 90 simulated steps per window each")
    p.add_argument("--physics", action=argparse.BooleanOptionalAction, default=True,
                   help="also the tracked rows anima, no_resforce, no_addact (kappa's samples followed by the tracker)")
    p.add_argument("--tracker", default="", help="tracker run folder, checkpoint or shipped name (default: the "
                                                 "protocol's shipped fine-tuned tracker, else the universal one)")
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
