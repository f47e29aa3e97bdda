"""``anima design train | evaluate | render | export | ship``: Transform2Act agent design.

RUN is a run directory of ``anima design train``, a shipped ``.pt`` file, or an env name (the shipped
pretrained design and controller of that env).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path


def _train(args: argparse.Namespace) -> int:
    from anima.config import config_from_args
    from anima.design.config import DesignConfig
    from anima.design.train import read_run_config, train_design

    run = Path(args.out)
    extra: dict = {}
    if args.resume and (run / "design.yaml").is_file():
        from anima.config import config_to_dict

        extra = config_to_dict(read_run_config(run))
    if args.minutes is not None and args.iterations is None:
        extra["iterations"] = 1_000_000  # the time budget decides
    cfg = config_from_args(DesignConfig, args, extra=extra)
    print(f"design {cfg.method} on {cfg.env} seed={cfg.seed} -> {run}", flush=True)
    start = time.time()

    def progress(iteration: int, m: dict) -> None:
        if iteration % args.log_every == 0:
            print(f"it {iteration} steps {m['env_steps'] / 1e3:.0f}k ret {m.get('charts/episode_return', math.nan):.1f}"
                  f" len {m.get('charts/episode_length', math.nan):.0f} sps {m['perf/steps_per_s']:.0f}", flush=True)

    summary = train_design(cfg, run, resume=args.resume, progress_fn=progress)
    print(f"done in {(time.time() - start) / 60:.1f} min: {json.dumps(summary)}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from anima.design.runs import load_run
    from anima.design.train import evaluate_design

    run = load_run(args.run, args.method)
    metrics = evaluate_design(run.policy, run.cfg, run.design, episodes=args.episodes, seed=args.seed,
                              sampled=args.sampled)
    out = {"env": run.cfg.env, "method": run.cfg.method, "reward": metrics["reward"],
           "distance_m": metrics["distance_m"], "num_joints": run.design.num_joints,
           "episodes": metrics["episodes"], **metrics, "design": run.design.summary(),
           "env_steps": run.info.get("env_steps")}
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    return 0


def _render(args: argparse.Namespace) -> int:
    from anima.design.runs import load_run
    from anima.design.viz import design_picture, render_design_episode

    run = load_run(args.run, args.method)
    stats = render_design_episode(run.policy, run.cfg, run.design, args.out, width=args.width, height=args.height)
    if args.png:
        from anima.render import write_png

        write_png(args.png, design_picture(run.cfg.env, run.design, args.width, args.height))
    print(f"wrote {args.out}: {stats['frames']} frames, reward {stats['reward']:.1f}, "
          f"{stats['distance_m']:.2f} m, {run.design.num_joints} joints")
    return 0


def _export(args: argparse.Namespace) -> int:
    from anima.atomic import atomic_write_text
    from anima.design.build import body_spec
    from anima.design.envs import get_spec
    from anima.design.runs import load_run, ship

    run = load_run(args.run, args.method)
    spec = body_spec(run.design, get_spec(run.cfg.env).world, prefix=args.prefix, root_joint=args.root_joint)
    spec.compile()  # refuse to write a body that does not compile
    atomic_write_text(args.out, spec.to_xml())
    written = [str(args.out)]
    if args.json:
        run.design.save_json(args.json)
        written.append(str(args.json))
    if args.controller:
        ship(args.run, args.controller, args.method)
        written.append(str(args.controller))
    print(f"wrote {' and '.join(written)} ({run.design.num_joints} joints, names prefixed {args.prefix!r})")
    return 0


def _ship(args: argparse.Namespace) -> int:
    from anima.design.runs import ship

    path = ship(args.run, args.out, args.method)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def _method_flag(parser: argparse.ArgumentParser) -> None:
    from anima.design.config import METHODS

    parser.add_argument("--method", choices=METHODS, default="transform2act",
                        help="which shipped design when RUN is an env name")


def register(sub: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.design.config import DesignConfig

    design = sub.add_parser("design", help="Transform2Act: design a body and its controller together",
                            epilog="example: anima design render swimmer -o swimmer.mp4")
    dsub = design.add_subparsers(dest="design_command", metavar="ACTION")

    p = dsub.add_parser("train", help="train Transform2Act (or a baseline) on a design env",
                        epilog="example: anima design train --env locomotion-2d --out runs/design-2d")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--log-every", type=int, default=1, help="print a line every N iterations")
    add_config_flags(p, DesignConfig)
    p.set_defaults(func=_train)

    p = dsub.add_parser("evaluate", help="episode reward and forward distance of the final design",
                        epilog="example: anima design evaluate swimmer")
    p.add_argument("run", help="run directory, shipped .pt file or env name (the shipped design of --method)")
    _method_flag(p)
    p.add_argument("--sampled", action="store_true", help="sample controls from the policy (default: mean)")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true",
                   help="one JSON object (keys env, method, reward, distance_m, num_joints, episodes, ...)")
    p.set_defaults(func=_evaluate)

    p = dsub.add_parser("render", help="MP4 of the final design driven by its controller",
                        epilog="example: anima design render swimmer -o swimmer.mp4")
    p.add_argument("run")
    _method_flag(p)
    p.add_argument("-o", "--out", required=True, type=Path)
    p.add_argument("--png", type=Path, default=None, help="also a PNG of the design at rest")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=360)
    p.set_defaults(func=_render)

    p = dsub.add_parser("export", help="the final design's body alone as MJCF, attachable into other models",
                        epilog="example: anima design export swimmer -o swimmer.xml")
    p.add_argument("run")
    _method_flag(p)
    p.add_argument("-o", "--out", required=True, type=Path, help="body MJCF (no floor, lights or slide joints)")
    p.add_argument("--prefix", default="design_", help="prefix of every name in the body")
    p.add_argument("--root-joint", choices=("free", "none"), default="free", help="the root body's joint")
    p.add_argument("--controller", type=Path, default=None,
                   help="also write the controller (.pt; anima.design.runs.load_run reads it)")
    p.add_argument("--json", type=Path, default=None, help="also write the design graph JSON here")
    p.set_defaults(func=_export)

    p = dsub.add_parser("ship", help="write the compact pretrained file of a run (< 2 MB)",
                        epilog="example: anima design ship runs/design-2d -o design.pt")
    p.add_argument("run")
    _method_flag(p)
    p.add_argument("-o", "--out", required=True, type=Path)
    p.set_defaults(func=_ship)
