"""``anima imitate | evaluate | render | plot | pretrained``: physics-based motion imitation.

RUN is a run directory, a checkpoint file or the name of a shipped policy (``anima pretrained``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path


def _imitate(args: argparse.Namespace) -> int:
    from anima.config import config_from_args, saved_config
    from anima.imitate.config import ImitateConfig, portable_clip
    from anima.imitate.runs import CONFIG_FILE
    from anima.imitate.train import train_imitation

    run = Path(args.out)
    extra = saved_config(run / CONFIG_FILE) if args.resume else {}
    if args.clip:
        extra["clip"] = portable_clip(str(Path(args.clip).resolve()))
    if args.minutes is not None and args.iterations is None:
        extra["iterations"] = 1_000_000  # the time budget decides
    cfg = config_from_args(ImitateConfig, args, extra=extra)
    if args.resume and not (run / "checkpoint.pt").is_file():
        print(f"{run}: no checkpoint yet, starting fresh")
    print(f"imitate {cfg.clip} rfc={cfg.rfc} seed={cfg.seed} -> {run}", flush=True)
    bar = _progress_bar(cfg, args.no_progress)
    start = time.time()

    def progress(iteration: int, m: dict) -> None:
        text = (f"it {iteration} steps {m['env_steps'] / 1e6:.2f}M ret {m.get('charts/episode_return', math.nan):.1f} "
                f"len {m.get('charts/episode_length', math.nan):.0f} sps {m['perf/steps_per_s']:.0f}")
        if bar is not None:
            bar.set_postfix_str(text, refresh=False)
            bar.update(1 if not cfg.minutes else min(m["time_s"] / 60.0, cfg.minutes) - bar.n)
        elif iteration % 5 == 0:
            print(text, flush=True)

    result = train_imitation(cfg, run, resume=args.resume, progress_fn=progress, eval_every=args.eval_every)
    if bar is not None:
        bar.close()
    print(f"done: {result.state.iteration} iterations, {result.state.env_steps:,} steps, "
          f"{result.state.elapsed_s / 60:.1f} min training ({(time.time() - start) / 60:.1f} min this call) -> {run}")
    return 0


def _progress_bar(cfg, disabled: bool):
    if disabled:
        return None
    from tqdm import tqdm

    if cfg.minutes:
        return tqdm(total=cfg.minutes, unit="min", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} min {postfix}")
    return tqdm(total=cfg.iterations, unit="it")


def _evaluate(args: argparse.Namespace) -> int:
    from anima.imitate.evaluate import evaluate
    from anima.imitate.runs import load_run
    from anima.imitate.train import time_to_success

    cfg, policy, state = load_run(args.run)
    metrics = evaluate(cfg, policy, episodes=args.episodes, seed=args.seed)
    metrics.update({"run": str(args.run), "clip": cfg.clip, "rfc": cfg.rfc,
                    "iterations": state.get("iteration"), "env_steps": state.get("env_steps"),
                    "train_minutes": round(state.get("elapsed_s", 0.0) / 60, 2)})
    first = time_to_success(args.run) if Path(args.run).is_dir() else None
    if first is not None:  # from the run's eval.csv: when it first tracked the whole clip within 50 mm
        metrics["minutes_to_success"] = round(first["time_s"] / 60, 2)
        metrics["steps_to_success"] = int(first["env_steps"])
    if args.json:
        print(json.dumps(metrics))
    else:
        for key, value in metrics.items():
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    return 0


def _render(args: argparse.Namespace) -> int:
    from anima.imitate.evaluate import run_episode
    from anima.imitate.render import render_episode
    from anima.imitate.runs import load_run
    from anima.sim.imitation import ImitationEnv

    cfg, policy, _ = load_run(args.run)
    env = ImitationEnv(cfg.env_config())
    episode = run_episode(policy, env)
    frames = render_episode(cfg, Path(cfg.clip).stem, episode, args.out, width=args.width, height=args.height,
                            side_offset=args.offset, png=args.png, camera=args.camera, shadows=args.shadows)
    print(f"wrote {args.out}: {frames} frames ({'fell' if episode.fell else 'tracked the whole clip'})")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from anima.imitate.plot import plot_runs

    plot_runs([Path(r) for r in args.runs], args.out, x=args.x, labels=args.labels)
    print(f"wrote {args.out}")
    return 0


def _pretrained(args: argparse.Namespace) -> int:
    from anima.imitate.runs import load_run, shipped_names

    for name in shipped_names():
        cfg, _, state = load_run(name)
        print(f"{name}: {cfg.clip} on {cfg.humanoid}, rfc={cfg.rfc}, {state.get('env_steps', 0):,} steps")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.imitate.config import ImitateConfig
    from anima.render import add_camera_flags

    p = sub.add_parser("imitate", help="train a policy that imitates a clip in physics (PPO + RFC)",
                       epilog="example: anima imitate --out runs/walk --minutes 15")
    p.add_argument("clip", nargs="?", default=None, help="clip file (default: the shipped CMU walk)")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--no-progress", action="store_true", help="log lines instead of a progress bar")
    p.add_argument("--eval-every", type=int, default=10, help="track the clip once every N iterations -> eval.csv")
    add_config_flags(p, ImitateConfig, skip=("clip",))
    p.set_defaults(func=_imitate)

    p = sub.add_parser("evaluate", help="tracking metrics of a policy (MPJPE, success, return)",
                       epilog="example: anima evaluate walk --json")
    p.add_argument("run", help="run directory, checkpoint or shipped policy name")
    p.add_argument("--episodes", type=int, default=5, help="episode 0 deterministic, the rest with noisy starts")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("render", help="MP4 of the simulated humanoid and its translucent reference",
                       epilog="example: anima render walk -o walk.mp4 --camera front")
    p.add_argument("run")
    p.add_argument("-o", "--out", required=True, type=Path)
    p.add_argument("--png", type=Path, default=None, help="also a PNG of the middle frame")
    p.add_argument("--offset", type=float, default=1.0, help="reference shifted sideways (m); 0 = overlaid")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    add_camera_flags(p)
    p.set_defaults(func=_render)

    p = sub.add_parser("plot", help="learning curves of runs in one PNG",
                       epilog="example: anima plot runs/walk runs/walk-none -o curves.png")
    p.add_argument("runs", nargs="+")
    p.add_argument("-o", "--out", required=True, type=Path)
    p.add_argument("--x", choices=("env_steps", "time_s"), default="env_steps")
    p.add_argument("--labels", nargs="*", default=None)
    p.set_defaults(func=_plot)

    p = sub.add_parser("pretrained", help="list the shipped imitation policies",
                       epilog="example: anima pretrained")
    p.set_defaults(func=_pretrained)
