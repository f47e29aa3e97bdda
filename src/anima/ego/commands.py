"""``anima ego render | train | eval | run``: egocentric pose from a head camera (thesis ch. 4 and 7).

Only parsing lives here; torch, mujoco and OpenCV are imported inside the command functions.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _render(args: argparse.Namespace) -> int:
    from anima.config import config_from_args
    from anima.ego.config import RenderConfig
    from anima.ego.dataset import make_dataset

    cfg = config_from_args(RenderConfig, args)
    written = make_dataset(args.clips, args.out, seed=args.seed, cfg=cfg)
    print(f"wrote {len(written)} sequences to {args.out} (schema: `anima ego render --help`, index.json)")
    return 0


def _check_method(args: argparse.Namespace, methods: tuple[str, ...]) -> None:
    from anima.errors import ConfigError

    if args.method not in methods:
        raise ConfigError(f"--task {args.task} takes --method {' or '.join(methods)}, not {args.method!r}")


def _train(args: argparse.Namespace) -> int:
    from anima.config import run_config_from_args
    from anima.ego.config import FORECAST_MODELS, ForecastConfig, TrainConfig

    if args.task == "forecast":
        _check_method(args, FORECAST_MODELS)
        return _train_forecast(args, run_config_from_args(ForecastConfig, args, Path(args.out) / "config.json"))
    _check_method(args, ("posereg",))
    from anima.ego.posereg import train

    cfg = run_config_from_args(TrainConfig, args, Path(args.out) / "config.json")
    print(f"ego train posereg: {cfg} -> {args.out}", flush=True)

    def progress(rec: dict) -> None:
        print(f"step {rec['step']}: train {rec['train_loss']:.4f} val {rec['val_loss']:.4f} "
              f"(best {rec['best_val']:.4f}) {rec['seconds']:.0f} s", flush=True)

    payload = train(cfg, args.data, args.out, resume=args.resume, progress=progress)
    print(f"posereg: {payload['step']} steps, {payload['seconds']:.0f} CPU s, best validation loss "
          f"{payload['best_val']:.4f} at step {payload['best_step']}")
    return 0


def _train_forecast(args: argparse.Namespace, cfg) -> int:
    import dataclasses

    from anima.atomic import atomic_write_text
    from anima.config import config_to_dict
    from anima.ego.forecast import train_forecaster

    cfg = dataclasses.replace(cfg, model=args.method)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(args.out) / "config.json", json.dumps(config_to_dict(cfg)))
    print(f"ego train forecast {cfg.model}: {cfg} -> {args.out}", flush=True)

    def progress(rec: dict) -> None:
        print(f"step {rec['step']}: train {rec['train_loss']:.4f} val e_pose_3s {rec['val_e_pose_3s']:.4f} "
              f"(best {rec['best_val']:.4f}) {rec['seconds']:.0f} s", flush=True)

    payload = train_forecaster(cfg, args.data, args.out, resume=args.resume, progress=progress)
    print(f"{cfg.model}: {payload['step']} steps, {payload['seconds']:.0f} CPU s, best validation e_pose_3s "
          f"{payload['best_val']:.4f} at step {payload['best_step']}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.ego.config import TASK_METHODS
    from anima.ego.dataset import load_folder
    from anima.ego.posereg import evaluate, load_model

    _check_method(args, TASK_METHODS[args.task])
    torch.set_num_threads(args.threads)
    seqs = load_folder(args.data)  # a wrong folder fails before the weights load
    est = load_model(args.run)
    if args.task == "forecast":
        res, extra = _eval_forecast(args, est, seqs)
    elif args.method == "tracked":
        res, extra = _eval_tracked(args, est, seqs)
    else:
        smooth = float(args.smooth or 0.0)  # the kinematic estimate filtered as --method tracked filters it
        res, extra = evaluate(est, seqs, method=args.method, smooth=smooth), {"smooth": smooth}
    counts = {key: res[key] for key in ("sequences", "frames") if key in res}  # forecasts count windows instead
    out = {**res["metrics"], **counts, "method": args.method,
           "task": args.task, "run": str(args.run or "shipped"), **extra}
    if args.per_sequence:
        out["per_sequence"] = res["per_sequence"]
    if args.json:
        print(json.dumps(out))
    else:
        for key, val in out.items():
            print(f"  {key:14s} {val:.4f}" if isinstance(val, float) else f"  {key:14s} {val}")
    return 0


def _eval_forecast(args: argparse.Namespace, est, seqs) -> tuple[dict, dict]:
    from anima.ego.forecast import evaluate_forecast, hold, load_forecaster

    if args.method == "hold":
        res = evaluate_forecast(est, hold, seqs)
        return res, {"windows": res["windows"]}
    if not args.forecaster:
        raise FileNotFoundError(f"--method {args.method} needs --forecaster RUN (`anima ego train --task forecast`)")
    res = evaluate_forecast(est, load_forecaster(args.forecaster), seqs)
    return res, {"forecaster": args.forecaster, "windows": res["windows"]}


def _tracker_and_threshold(args: argparse.Namespace, est):
    from anima.config import config_from_args
    from anima.ego.config import TrackedConfig
    from anima.ego.tracked import Tracker, load_threshold

    tracker = Tracker.load(config_from_args(TrackedConfig, args))
    return tracker, None if args.failsafe == "none" else load_threshold(args.failsafe, est, tracker)


def _eval_tracked(args: argparse.Namespace, est, seqs) -> tuple[dict, dict]:
    from anima.config import config_to_dict
    from anima.ego.tracked import evaluate_tracked

    tracker, threshold = _tracker_and_threshold(args, est)
    res = evaluate_tracked(est, tracker, seqs, threshold)
    return res, {**config_to_dict(tracker.cfg), "tracker_fingerprint": tracker.fingerprint,
                 "failsafe_threshold": threshold, "tracking_ms_per_frame": res["tracking_ms_per_frame"]}


def _failsafe(args: argparse.Namespace) -> int:
    import torch

    from anima.config import config_from_args
    from anima.ego.config import TrackedConfig
    from anima.ego.dataset import load_folder
    from anima.ego.posereg import load_model
    from anima.ego.tracked import Tracker, calibrate, save_calibration

    torch.set_num_threads(args.threads)
    seqs = load_folder(args.data)
    cfg = config_from_args(TrackedConfig, args)
    record = calibrate(load_model(args.run), Tracker.load(cfg), seqs)
    record.update(data=str(args.data), run=str(args.run or "shipped"), tracker_name=cfg.tracker)
    save_calibration(args.out, record)
    print(f"wrote {args.out}: typical value (median over {record['steps']} steps of {record['takes']} takes) "
          f"{record['typical_value']:.4f}, threshold {record['threshold']:.4f} (kappa {record['kappa']}), "
          f"{record['falls']} falls")
    return 0


def _run(args: argparse.Namespace) -> int:
    import torch

    from anima.ego.posereg import load_model
    from anima.ego.viz import run_video

    torch.set_num_threads(args.threads)
    est = load_model(args.run)
    tracker, threshold = _tracker_and_threshold(args, est) if args.method == "tracked" else (None, None)
    info = run_video(est, args.video, args.output, tracker=tracker, threshold=threshold)
    print(f"wrote {args.output}: {info['frames']} frames; estimation loop (flow + encoder) "
          f"{info['loop_fps']:.0f} frames per CPU second on {args.threads} thread(s): flow {info['flow_ms']:.2f} ms, "
          f"encoder {info['encode_ms']:.2f} ms per frame; BiLSTM + MLP {info['decode_ms']:.2f} ms per frame")
    if tracker is not None:
        print(f"tracker (policy + simulation) {info['track_ms']:.2f} ms per frame; whole loop "
              f"{info['full_loop_fps']:.0f} frames per CPU second; {info['n_reset']} resets "
              f"({info['n_failsafe']} by the fail-safe)")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    import dataclasses

    from anima.config import add_config_flags
    from anima.ego.config import (
        EVAL_BASELINES,
        METHODS,
        TASKS,
        ForecastConfig,
        RenderConfig,
        TrackedConfig,
        TrainConfig,
    )
    from anima.ego.dataset import __doc__ as schema

    top = subparsers.add_parser("ego", help="egocentric pose: the wearer's body from a head-mounted camera")
    sub = top.add_subparsers(dest="ego_command", metavar="ACTION")
    top.set_defaults(func=lambda a: (top.print_help(), 2)[1])

    p = sub.add_parser("render", help="mocap clips -> head-camera sequences (frames, flow, GT states) + mp4",
                       description=schema, formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog="example: anima ego render --clips ../shared/data/mocap/cmu_amc_large/splits/train.txt "
                              "--max-clips 60 --out runs/ego/data/cross/train")
    p.add_argument("--clips", nargs="+", required=True, help="clip list files (one path per line), folders or clips")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="clip subset, chaining order and scenes")
    add_config_flags(p, RenderConfig)
    p.set_defaults(func=_render)

    p = sub.add_parser("train", help="train PoseReg (flow -> CNN -> BiLSTM -> per-frame state) or a forecasting "
                                     "baseline (erd, aclstm: past angles -> future angles)",
                       epilog="example: anima ego train --task estimate --method posereg "
                              "--data runs/ego/data/cross/train --out runs/ego_posereg --minutes 10; "
                              "anima ego train --task forecast --method erd --data ... --out runs/ego_erd --minutes 3")
    p.add_argument("--task", choices=TASKS, default="estimate")
    p.add_argument("--method", choices=METHODS, default="posereg", help="posereg (estimate); erd, aclstm (forecast)")
    p.add_argument("--data", required=True, help="folder of training sequences (validation is carved from it)")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly")
    add_config_flags(p, TrainConfig)
    shared = {f.name for f in dataclasses.fields(TrainConfig)} | {"model"}
    add_config_flags(p, ForecastConfig, skip=tuple(shared))  # a shared flag (--minutes, --lr, ...) sets both
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="E_pose, E_vel, A_accl (estimate) or e_pose_1s, e_pose_3s (forecast), digest §7.4; "
                                    "hands left out; averaged over sequences",
                       epilog="example: anima ego eval --data runs/ego/data/cross/test --task estimate "
                              "--method posereg")
    p.add_argument("--data", required=True, help="folder of sequences")
    p.add_argument("--task", choices=TASKS, default="estimate")
    p.add_argument("--method", choices=METHODS + EVAL_BASELINES, default="posereg",
                   help="posereg; mean-pose: the run's training mean angles at every frame (ignores the video); "
                        "tracked: PoseReg's estimate followed in physics by the universal tracker, value-based "
                        "fail-safe (adds n_reset, n_failsafe, n_fall); forecast: hold (PoseReg's last observed "
                        "frame held), erd, aclstm (--forecaster RUN)")
    p.add_argument("--run", default=None, help="PoseReg run directory or checkpoint (default: the shipped weights)")
    p.add_argument("--forecaster", default=None, help="forecast run directory or checkpoint (method erd, aclstm)")
    add_config_flags(p, TrackedConfig, skip=("kappa",))
    _failsafe_flag(p)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--per-sequence", action="store_true", help="also give each sequence's metrics")
    p.set_defaults(func=_eval)

    p = sub.add_parser("failsafe", help="calibrate the value-based fail-safe on training takes (typical value)",
                       description="The median value of the tracker's critic over every step of it following "
                                   "PoseReg's estimates of the training takes (no fail-safe); `ego eval --method "
                                   "tracked` resets when V(s) < kappa x that median (module anima.ego.tracked).",
                       epilog="example: anima ego failsafe --data runs/ego/data/cross/train -o failsafe.json")
    p.add_argument("--data", required=True, help="folder of training sequences (never the test folder)")
    p.add_argument("-o", "--out", required=True, help="calibration .json")
    p.add_argument("--run", default=None, help="PoseReg run directory or checkpoint (default: the shipped weights)")
    add_config_flags(p, TrackedConfig)
    p.add_argument("--threads", type=int, default=1)
    p.set_defaults(func=_failsafe)

    p = sub.add_parser("run", help="a head-camera video -> the estimated body beside it (mp4)",
                       epilog="example: anima ego run runs/ego/data/cross/test/headcam/07_00.mp4 -o est.mp4 "
                              "(the input must match the virtual camera: square, the model's size, 30 fps)")
    p.add_argument("video", help="head-camera mp4: square frames of the model's size, 30 fps")
    p.add_argument("-o", "--output", required=True, help="output .mp4")
    p.add_argument("--method", choices=("posereg", "tracked"), default="tracked",
                   help="tracked: the simulated humanoid following PoseReg's estimate (default); posereg: the "
                        "kinematic estimate")
    p.add_argument("--run", default=None, help="PoseReg run directory or checkpoint (default: the shipped weights)")
    add_config_flags(p, TrackedConfig, skip=("kappa",))
    _failsafe_flag(p)
    p.add_argument("--threads", type=int, default=1)
    p.set_defaults(func=_run)


def _failsafe_flag(p: argparse.ArgumentParser) -> None:
    from anima.ego.config import SHIPPED_FAILSAFE

    p.add_argument("--failsafe", default=str(SHIPPED_FAILSAFE),
                   help="fail-safe calibration from `anima ego failsafe` (default: the shipped one), or none")
