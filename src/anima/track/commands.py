"""``anima track train | eval | render``: one physics policy that tracks any motion clip.

RUN is a tracker run directory, a checkpoint file or the name of a shipped tracker.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def _absolute(sources: list[str]) -> tuple[str, ...]:
    """Clip sources as absolute paths, so a resumed run finds them from any working directory."""
    return tuple(str(Path(s).expanduser().absolute()) for s in sources)


def _train(args: argparse.Namespace) -> int:
    from anima.config import config_from_args, saved_config
    from anima.track.config import TrackConfig
    from anima.track.runs import CONFIG_FILE
    from anima.track.train import train_tracker

    run = Path(args.out)
    extra = saved_config(run / CONFIG_FILE) if args.resume else {}
    if args.clips:
        extra["clips"] = _absolute(args.clips)
    if not extra.get("clips"):
        raise SystemExit("anima track train: --clips is required (unless --resume finds the run's own)")
    cfg = config_from_args(TrackConfig, args, extra=extra)
    if args.resume and not (run / "checkpoint.pt").is_file():
        print(f"{run}: no checkpoint yet, starting fresh")

    def progress(iteration: int, m: dict) -> None:
        if iteration % args.log_every == 0:
            print(f"it {iteration} steps {m['env_steps'] / 1e6:.2f}M min {m['time_s'] / 60:.1f} "
                  f"ret {m.get('charts/episode_return', math.nan):.1f} "
                  f"len {m.get('charts/episode_length', math.nan):.0f} sps {m['perf/steps_per_s']:.0f}", flush=True)

    result = train_tracker(cfg, run, resume=args.resume, progress_fn=progress)
    print(f"done: {result.state.iteration} iterations, {result.state.env_steps:,} steps, "
          f"{result.state.elapsed_s / 60:.1f} min training -> {run}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from anima.track.evaluate import by_category, evaluate_tracker, read_categories
    from anima.track.library import load_library
    from anima.track.runs import load_tracker

    cfg, policy, state = load_tracker(args.run)
    library = load_library(args.clips, cfg.humanoid, cfg.env_config().policy_hz, args.cache_dir, args.strict,
                           args.skeleton)
    metrics = {"run": str(args.run), "iterations": state.get("iteration"),
               "train_minutes": round(state.get("elapsed_s", 0.0) / 60, 2),
               **evaluate_tracker(cfg, policy, library)}
    if args.categories:
        metrics["per_category"] = by_category(metrics["per_clip"], read_categories(args.categories))
    if args.json:
        print(json.dumps(metrics))
        return 0
    for key, value in metrics.items():
        if key not in ("per_clip", "per_category"):
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    for clip in metrics["per_clip"]:
        print(f"  {clip['name']}: {clip['frames']} frames, {'success' if clip['success'] else 'FAIL'}, "
              f"{clip['mpjpe_mm']:.1f} mm")
    return 0


def _render(args: argparse.Namespace) -> int:
    from anima.imitate.evaluate import run_episode
    from anima.imitate.render import render_episode
    from anima.sim.imitation import ImitationEnv
    from anima.track.library import load_library
    from anima.track.runs import load_tracker

    cfg, policy, _ = load_tracker(args.run)
    library = load_library([args.clip], cfg.humanoid, cfg.env_config().policy_hz, args.cache_dir, True,
                           args.skeleton)
    env = ImitationEnv(cfg.env_config(), motions=library.motions)
    episode = run_episode(policy, env)
    frames = render_episode(cfg.humanoid, library.names[0], episode, args.out, width=args.width,
                            height=args.height, side_offset=args.offset, camera=args.camera, shadows=args.shadows)
    print(f"wrote {args.out}: {frames} frames ({'fell' if episode.fell else 'tracked the whole clip'})")
    return 0


def _library_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--skeleton", default=None, help="ASF for AMC clips (default: the one beside each clip)")
    p.add_argument("--cache-dir", default=None, help="library cache folder (default: ~/.cache/anima/track)")


def register(sub: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.render import add_camera_flags
    from anima.track.config import TrackConfig

    top = sub.add_parser("track", help="universal motion tracker: one policy for any clip")
    actions = top.add_subparsers(dest="track_command", metavar="ACTION")
    top.set_defaults(func=lambda a: (top.print_help(), 2)[1])

    p = actions.add_parser("train", help="train a tracker on a motion library (PPO, hard-negative sampling)")
    p.add_argument("--clips", nargs="+", default=None, help="clip files, folders, globs or list files")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--log-every", type=int, default=5, help="print a progress line every N iterations")
    add_config_flags(p, TrackConfig, skip=("clips",))
    p.set_defaults(func=_train)

    p = actions.add_parser("eval", help="success and MPJPE of a tracker on clips (one JSON object with --json)")
    p.add_argument("run", help="run directory, checkpoint or shipped tracker name")
    p.add_argument("--clips", nargs="+", required=True, help="clip files, folders, globs or list files")
    p.add_argument("--strict", action="store_true", help="a clip that fails to load is an error")
    p.add_argument("--categories", default=None, help="CSV with clip and category columns (e.g. the dataset's "
                                                        "manifest.csv): adds per_category")
    p.add_argument("--json", action="store_true", help="one JSON object")
    _library_flags(p)
    p.set_defaults(func=_eval)

    p = actions.add_parser("render", help="MP4 of the tracker following a clip beside its reference")
    p.add_argument("run")
    p.add_argument("clip", help="any supported clip (ASF/AMC, BVH, DeepMimic)")
    p.add_argument("-o", "--out", required=True, type=Path)
    p.add_argument("--offset", type=float, default=1.0, help="reference shifted sideways (m); 0 = overlaid")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    _library_flags(p)
    add_camera_flags(p)
    p.set_defaults(func=_render)
