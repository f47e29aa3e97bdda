"""``anima info`` and ``anima replay``: look at a clip without any training."""

from __future__ import annotations

import argparse
from pathlib import Path

from anima.paths import MOCAP_ASSETS

DEFAULT_CLIP = MOCAP_ASSETS / "02_01.amc"
DEFAULT_SKELETON = MOCAP_ASSETS / "08.asf"


def _load(args: argparse.Namespace):
    from anima.motion import load_motion

    clip = Path(args.path) if args.path else DEFAULT_CLIP
    skeleton = args.skeleton or (DEFAULT_SKELETON if clip == DEFAULT_CLIP else None)
    return load_motion(clip, skeleton=skeleton)


def cmd_info(args: argparse.Namespace) -> int:
    m = _load(args)
    fps = f"{m.fps:g}"
    lines = {
        "name": m.name,
        "frames": m.num_frames,
        "fps": fps,
        "duration": f"{m.duration:.3f}",
        "joints": m.skeleton.num_joints,
        "dofs": m.skeleton.num_dofs + 6,
        "hinges": m.skeleton.num_dofs,
        "cyclic": str(m.cyclic).lower(),
    }
    for key, value in lines.items():
        print(f"{key}: {value}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from anima.motion.replay import replay

    m = _load(args)
    out = args.output
    if out is None and args.png is None:
        raise FileNotFoundError("give -o OUT.mp4 and/or --png OUT.png")
    stats = replay(m, out, fps=args.fps, width=args.width, height=args.height, png=args.png, camera=args.camera,
                   shadows=args.shadows)
    where = ", ".join(str(p) for p in (out, args.png) if p)
    print(f"wrote {where}: {stats['frames']} frames at {args.width}x{args.height}, "
          f"{stats['render_fps']:.1f} frames/s rendered")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from anima.render import add_camera_flags

    p = sub.add_parser("info", help="print a clip's frames, fps, duration, joints, DoFs")
    p.add_argument("path", nargs="?", help="motion file (.amc, .bvh, DeepMimic .txt); default: shipped CMU walk")
    p.add_argument("--skeleton", help="ASF for an AMC, or a DeepMimic character file")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("replay", help="render a clip kinematically on its humanoid to MP4 / PNG")
    p.add_argument("path", nargs="?", help="motion file; default: shipped CMU walk 02_01 on subject 08")
    p.add_argument("--skeleton", help="ASF for an AMC, or a DeepMimic character file")
    p.add_argument("-o", "--output", type=Path, help="output MP4")
    p.add_argument("--png", type=Path, help="also write a PNG snapshot of the middle frame")
    p.add_argument("--fps", type=float, default=30.0, help="video frame rate (the clip is resampled)")
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    add_camera_flags(p)
    p.set_defaults(func=cmd_replay)
