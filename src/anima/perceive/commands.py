"""``anima perceive train | eval | cameras | run``: 3D human motion from 2D keypoints (thesis ch. 5).

Only parsing lives here; torch and the models are imported inside the command functions.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _train(args: argparse.Namespace) -> int:
    import torch

    from anima.config import run_config_from_args
    from anima.perceive import models
    from anima.perceive.config import TrainConfig
    from anima.perceive.humaneva import load_humaneva
    from anima.perceive.train import build_data, train

    cfg = run_config_from_args(TrainConfig, args, Path(args.out) / "config.json")
    torch.set_num_threads(cfg.threads)
    print(f"perceive train: {cfg} -> {args.out}", flush=True)
    clips = models.cmu_train_clips() if cfg.cmu_views > 0 and cfg.cmu_fraction > 0 else None
    data = build_data(cfg, load_humaneva(), models.cameras(), clips)

    def progress(rec: dict) -> None:
        print(f"step {rec['step']} ({rec['seconds']:.0f} CPU s): train {rec['train_mpjpe_mm']:.1f} mm, "
              f"val {rec['val_mpjpe_mm']:.1f} mm (best {rec['best_val_mpjpe_mm']:.1f})", flush=True)

    payload = train(cfg, data, args.out, resume=args.resume, progress=progress)
    print(f"{payload['step']} steps, {payload['seconds']:.0f} CPU s, "
          f"best validation MPJPE {payload['best_val']:.1f} mm")
    return 0


def _train_refine(args: argparse.Namespace) -> int:
    import torch

    from anima.config import run_config_from_args
    from anima.perceive import models
    from anima.perceive.config import RefineConfig
    from anima.perceive.humaneva import load_humaneva
    from anima.perceive.refine_train import load_data, train_refiner
    from anima.perceive.tracked import load_tracked

    cfg = run_config_from_args(RefineConfig, args, Path(args.out) / "config.json")
    torch.set_num_threads(cfg.threads)
    print(f"perceive train-refine: {cfg} -> {args.out}", flush=True)
    humaneva = load_humaneva()
    rate = load_tracked(args.tracker).fps  # the samples are at the tracker's rate, as the pipeline makes them
    data = load_data(models.kinpose(args.run).model, humaneva.train, humaneva.val, models.cameras(), cfg, rate,
                     models.refine_cache_path())
    print(f"{len(data.train)} training and {len(data.val)} validation frames at {rate:g} Hz", flush=True)

    def progress(rec: dict) -> None:
        print(f"step {rec['step']} ({rec['seconds']:.0f} CPU s): loss {rec['train_loss']:.4f}, "
              f"val {rec['val_mpjpe_mm']:.1f} mm (best {rec['best_val_mpjpe_mm']:.1f})", flush=True)

    payload = train_refiner(cfg, data, args.out, resume=args.resume, progress=progress)
    print(f"{payload['step']} steps, {payload['seconds']:.0f} CPU s, best validation MPJPE {payload['best_val']:.1f} "
          f"mm (unrefined {payload['val_unrefined_mm']:.1f} mm)")
    return 0


def _export(args: argparse.Namespace) -> int:
    from anima.checkpoint import load_checkpoint
    from anima.perceive.models import SHIPPED_KINPOSE, SHIPPED_REFINER
    from anima.perceive.refine import FORMAT as REFINE_FORMAT
    from anima.perceive.train import export_weights

    payload = load_checkpoint(Path(args.run) / "checkpoint.pt")
    out = args.output or (SHIPPED_REFINER if payload.get("format") == REFINE_FORMAT else SHIPPED_KINPOSE)
    export_weights(payload, out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): step {payload['step']}, {payload['seconds']:.0f} CPU s, "
          f"best validation MPJPE {payload['best_val']:.1f} mm")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.perceive import models
    from anima.perceive.evaluate import evaluate
    from anima.perceive.humaneva import load_humaneva

    _check_refine(args)
    torch.set_num_threads(1)
    kinpose = models.kinpose(args.run)
    takes = load_humaneva().split(args.split)
    if args.model == "tracked":
        return _eval_tracked(args, kinpose, takes)
    res = evaluate(kinpose.model, takes, models.cameras(), args.input, kinpose.sole_offset_m)
    out = {"dataset": args.dataset, "model": args.model, "input": args.input, "split": args.split, **res}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"KinPose on HumanEva-I {args.split} ({args.input} input): {res['sequences']} sequences, "
          f"{res['frames']} frames, {res['fps']:.0f} fps (one core, CPU time)")
    _print_table({"Walk+Jog+Box": res, **res["per_action"], "all actions": res["all_actions"]})
    print(f"  ground truth: fs {res['all_actions']['gt_fs']:.1f} mm, gp {res['all_actions']['gt_gp']:.1f} mm")
    return 0


def _print_table(rows: dict[str, dict]) -> None:
    print(f"  {'':16s}" + "".join(f"{m:>9s}" for m in ("mpjpe", "pa_mpjpe", "accel", "fs", "gp")))
    for name, row in rows.items():
        print(f"  {name:16s}" + "".join(f"{row[m]:9.1f}" for m in ("mpjpe", "pa_mpjpe", "accel", "fs", "gp")))


def _eval_tracked(args: argparse.Namespace, kinpose, takes: list) -> int:
    import sys

    from anima.perceive import models
    from anima.perceive.tracked import ROWS, evaluate_tracked, load_tracked

    tracker = load_tracked(args.tracker, residual=args.residual, angle_residuals=args.angle_residuals,
                           smoothing_s=args.smoothing, refiner=_refiner(args),
                           evidence_smoothing_s=_refine_smoothing(args), body=args.body,
                           body_limit=args.body_limit)
    progress = (lambda line: print(line, file=sys.stderr, flush=True)) if args.verbose else None
    res = evaluate_tracked(kinpose.model, tracker, takes, models.cameras(), args.input, kinpose.sole_offset_m,
                           progress)
    out = {"dataset": args.dataset, "model": args.model, "input": args.input, "split": args.split,
           "tracker": args.tracker, "refiner": args.refiner if args.refine else None, "body": args.body,
           "body_limit": args.body_limit, **res}
    if args.json:
        print(json.dumps(out))
        return 0
    refined = " + refinement" if args.refine else ""
    print(f"KinPose{refined} + universal tracker on HumanEva-I {args.split} ({args.input} input), "
          f"at {res['rate_hz']:g} Hz: "
          f"{res['sequences']} sequences, {res['frames']} frames, {res['resets']} resets "
          f"({res['resets_per_minute']:.1f} per minute), residual force {res['residual_force_n']:.0f} N, "
          f"{res['fps']:.0f} fps policy + simulation ({res['fps_pipeline']:.0f} with lifting and IK; "
          "one core, CPU time)")
    for scope, pick in (("Walk+Jog+Box", lambda t: t), ("all actions", lambda t: t["all_actions"])):
        print(f" {scope}:")
        _print_table({row: pick(res["rows"][row]) for row in ROWS if row in res["rows"]})
    return 0


def _refiner(args: argparse.Namespace):
    """The refinement unit of ``--refine`` (``--refiner``, else the shipped one), or None."""
    from anima.perceive import models

    return models.refiner(args.refiner, args.refine_iterations) if args.refine else None


def _refine_smoothing(args: argparse.Namespace) -> float:
    from anima.perceive.config import REFINE_SMOOTHING_S

    return 0.0 if not args.refine else REFINE_SMOOTHING_S if args.refine_smoothing is None else args.refine_smoothing


def _check_refine(args: argparse.Namespace) -> None:
    from anima.errors import ConfigError

    if args.model != "tracked" and (args.refine or args.refiner or args.refine_iterations
                                    or args.refine_smoothing is not None):
        raise ConfigError("--refine and its options need --model tracked (the refinement works on the IK pose of "
                          "the tracked pipeline)")
    if args.model != "tracked" and args.body != "cmu08":
        raise ConfigError("--body needs --model tracked (the humanoid of the tracked pipeline)")
    if args.body_limit < 1.0:
        raise ConfigError(f"--body-limit must be >= 1, got {args.body_limit}")
    if args.refine_iterations is not None and args.refine_iterations < 1:
        raise ConfigError(f"--refine-iterations must be >= 1, got {args.refine_iterations}")


def _cameras(args: argparse.Namespace) -> int:
    from anima.perceive.cameras import humaneva_cameras

    fitted = humaneva_cameras(refit=args.refit)
    if args.json:
        print(json.dumps({"cameras": {k: c.to_dict() for k, c in fitted["cameras"].items()},
                          "errors": fitted["errors"]}))
        return 0
    print("HumanEva-I cameras recovered from the Train 3D <-> 2D pairs (reprojection error, mean px; "
          "validate = held-out takes)")
    print(f"  {'camera':7s} {'fx':>7s} {'fy':>7s} {'cx':>6s} {'cy':>6s} {'k1':>7s} {'k2':>7s} {'height':>6s} "
          f"{'pinhole train/val':>18s} {'+radial train/val':>18s}")
    for name, cam in fitted["cameras"].items():
        e = fitted["errors"][name]
        print(f"  {name:7s} {cam.K[0, 0]:7.1f} {cam.K[1, 1]:7.1f} {cam.K[0, 2]:6.1f} {cam.K[1, 2]:6.1f} "
              f"{cam.dist[0]:7.3f} {cam.dist[1]:7.3f} {cam.center[2]:6.2f} "
              f"{e['pinhole_train']:9.3f}/{e['pinhole_validate']:.3f} {e['full_train']:9.3f}/{e['full_validate']:.3f}")
    return 0


def _run(args: argparse.Namespace) -> int:
    import torch

    from anima.perceive import models
    from anima.perceive.run import estimate, read_keypoints, run_metrics, skeleton_frames, write_poses
    from anima.render import write_video

    _check_refine(args)
    torch.set_num_threads(1)
    data = read_keypoints(args.keypoints)
    kinpose = models.kinpose(args.run)
    joints = estimate(kinpose.model, data)
    out = {"input": str(args.keypoints), "video": str(args.output), "model": args.model}
    if args.model == "tracked":
        out.update(_run_tracked(args, data, joints, kinpose.sole_offset_m))
    else:
        if args.out_npz:
            write_poses(args.out_npz, joints, data.fps)
        title = f"KinPose: {Path(args.keypoints).name}"
        out["frames"] = write_video(args.output, skeleton_frames(data, joints, title), data.fps)
        if data.gt is not None:
            out.update(run_metrics(joints, data.gt, kinpose.sole_offset_m))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"wrote {args.output} ({out['frames']} frames)" + (f" and {args.out_npz}" if args.out_npz else ""))
        for key in ("mpjpe", "pa_mpjpe", "accel", "fs", "gp", "resets"):
            if key in out:
                print(f"  {key:9s} {out[key]:.1f}")
    return 0


def _run_tracked(args: argparse.Namespace, data, joints, sole_m: float) -> dict:
    """The tracked part of ``perceive run``: follow, write the video (and poses), and the metrics."""
    from anima.perceive.refine import evidence_of
    from anima.perceive.run import resample, tracked_video_frames, write_poses
    from anima.perceive.tracked import fit_body, load_tracked, sequence_rows, smoothed_estimate, track
    from anima.render import write_video

    tracker = load_tracked(args.tracker, smoothing_s=args.smoothing, refiner=_refiner(args),
                           evidence_smoothing_s=_refine_smoothing(args), body=args.body,
                           body_limit=args.body_limit)
    # fitted here (track would fit it too) so that the video shows the humanoid that was simulated
    tracker = fit_body(tracker, smoothed_estimate(joints, data.fps, tracker.fps, tracker.smoothing_s)[0])
    seq = track(tracker, joints, data.fps, name=Path(args.keypoints).stem,
                evidence=evidence_of(data.keypoints, data.confidence, data.camera, data.fps, tracker.fps))
    if args.out_npz:
        write_poses(args.out_npz, seq.sim_joints, tracker.fps)
    title = f"KinPose{' + refinement' if args.refine else ''} + universal tracker: {Path(args.keypoints).name}"
    out = {"frames": write_video(args.output, tracked_video_frames(tracker, data, seq, title), tracker.fps),
           "rate_hz": tracker.fps, "resets": len(seq.resets), "residual_force_n": seq.residual_force_n}
    if data.gt is not None:
        gt = resample(data.gt, data.fps, tracker.fps)[0][: seq.num_frames]
        rows = sequence_rows(seq, joints, gt, sole_m)
        out.update({k: v for k, (v, _) in rows["tracked"].items()})
        out["rows"] = {row: {k: v for k, (v, _) in metrics.items()} for row, metrics in rows.items()}
    return out


def _add_tracked_flags(parser: argparse.ArgumentParser) -> None:
    from anima.perceive.config import BODIES, BODY_LIMIT, REFINE_SMOOTHING_S, TRACKED_SMOOTHING_S

    parser.add_argument("--tracker", default="tracker",
                        help="--model tracked: the tracker (shipped name, run, checkpoint)")
    parser.add_argument("--smoothing", type=float, default=TRACKED_SMOOTHING_S,
                        help="--model tracked: Gaussian sigma (s) on the estimate before IK (default: the one "
                             "picked on the validation carve)")
    parser.add_argument("--refine", action="store_true",
                        help="--model tracked: refine the IK pose on the keypoints (SimPoE's refinement unit) "
                             "before tracking; adds the rows refined, refined_bones")
    parser.add_argument("--refiner", default=None, help="--refine: the unit (run or checkpoint; default: shipped)")
    parser.add_argument("--refine-smoothing", type=float, default=None,
                        help="--refine: Gaussian sigma (s) on the keypoints the unit reads, confidence-weighted "
                             f"(default {REFINE_SMOOTHING_S}: picked on the validation carve)")
    parser.add_argument("--refine-iterations", type=int, default=None,
                        help="--refine: iterations (default: the number it was trained with)")
    parser.add_argument("--body", choices=BODIES, default="cmu08",
                        help="--model tracked: the humanoid: cmu08 as the tracker was trained, or fitted to each "
                             "sequence's estimated bone lengths, by one factor (uniform) or per segment")
    parser.add_argument("--body-limit", type=float, default=BODY_LIMIT,
                        help="--body uniform|segments: every factor lies in [1/limit, limit] (default: picked on "
                             "the validation carve)")


def register(subparsers: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.perceive.config import DATASETS, INPUTS, MODELS, RefineConfig, TrainConfig

    top = subparsers.add_parser("perceive", help="3D human motion from 2D keypoints (KinPose, + universal tracker)")
    sub = top.add_subparsers(dest="perceive_command", metavar="ACTION")
    top.set_defaults(func=lambda a: (top.print_help(), 2)[1])

    p = sub.add_parser("train", help="train the kinematic lifter on HumanEva-I Train (+ CMU virtual views)",
                       epilog="example: anima perceive train --dataset humaneva --model kinematic --minutes 20 "
                              "--out runs/kinpose")
    p.add_argument("--dataset", choices=DATASETS, default="humaneva")
    p.add_argument("--model", choices=("kinematic",), default="kinematic", help="the trainable model: KinPose")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly")
    add_config_flags(p, TrainConfig)
    p.set_defaults(func=_train)

    p = sub.add_parser("train-refine", help="pretrain SimPoE's refinement unit (MSE) on KinPose's IK'd estimates",
                       epilog="example: anima perceive train-refine --minutes 10 --out runs/refine")
    p.add_argument("--dataset", choices=DATASETS, default="humaneva")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly")
    p.add_argument("--run", default=None, help="the KinPose whose estimates it refines (default: the shipped one)")
    p.add_argument("--tracker", default="tracker", help="the tracker whose rate the samples take")
    add_config_flags(p, RefineConfig)
    p.set_defaults(func=_train_refine)

    p = sub.add_parser("export", help="the validation-picked weights of a run (KinPose or refinement unit) as a "
                                      "small model file")
    p.add_argument("run", help="run directory (its checkpoint.pt; a run still training is fine)")
    p.add_argument("-o", "--output", type=Path, default=None, help="output file (default: the shipped model)")
    p.set_defaults(func=_export)

    p = sub.add_parser("eval", help="MPJPE, PA-MPJPE, Accel, FS, GP, fps on HumanEva-I Validate",
                       epilog="example: anima perceive eval --dataset humaneva --model tracked --input noisy --json")
    p.add_argument("--dataset", choices=DATASETS, default="humaneva")
    p.add_argument("--model", choices=MODELS, default="kinematic")
    p.add_argument("--run", default=None, help="run directory or checkpoint (default: the shipped model)")
    p.add_argument("--input", choices=INPUTS, default="clean", help="GT 2D keypoints, or with detector corruption")
    p.add_argument("--split", choices=("test", "val"), default="test",
                   help="test: Validate/S1-3; val: the validation carve of Train (make choices there)")
    p.add_argument("--residual", action=argparse.BooleanOptionalAction, default=True,
                   help="--model tracked: the tracker's residual forces (--no-residual: none)")
    p.add_argument("--angle-residuals", action=argparse.BooleanOptionalAction, default=True,
                   help="--model tracked: the tracker's residual target angles (--no-angle-residuals: PD to the "
                        "reference)")
    _add_tracked_flags(p)
    p.add_argument("--verbose", action="store_true", help="one progress line per sequence on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_eval)

    p = sub.add_parser("run", help="your own 2D keypoints -> world 3D joints and a video from the input camera",
                       epilog="example: anima perceive run keypoints.npz -o out.mp4 --out-npz poses.npz --json "
                              "(input format: README, anima.perceive.run)")
    p.add_argument("keypoints", type=Path, help="npz with keypoints_2d [T, 15, 2], K, R, t, fps (+ confidence, gt_3d)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output .mp4")
    p.add_argument("--out-npz", type=Path, default=None, help="also write joints_3d [T, 15, 3] (world, m) and fps")
    p.add_argument("--run", default=None, help="run directory or checkpoint (default: the shipped model)")
    p.add_argument("--model", choices=MODELS, default="kinematic",
                   help="tracked: the simulated humanoid (30 Hz) beside the kinematic estimate")
    _add_tracked_flags(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (with gt_3d: the metrics of eval)")
    p.set_defaults(func=_run)

    p = sub.add_parser("cameras", help="the recovered HumanEva-I cameras and their reprojection errors")
    p.add_argument("--refit", action="store_true", help="fit again instead of reading the cache")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cameras)
