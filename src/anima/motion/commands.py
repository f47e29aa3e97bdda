"""``anima info`` and ``anima replay``: look at a clip without any training."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from anima.paths import MOCAP_ASSETS

DEFAULT_CLIP = MOCAP_ASSETS / "02_01.amc"
DEFAULT_SKELETON = MOCAP_ASSETS / "08.asf"


def _load(args: argparse.Namespace):
    from anima.motion import load_motion

    clip = Path(args.path) if args.path else DEFAULT_CLIP
    skeleton = args.skeleton or (DEFAULT_SKELETON if clip == DEFAULT_CLIP else None)
    return load_motion(clip, skeleton=skeleton, unit=args.unit)


def _on_humanoid(motion, args: argparse.Namespace):
    """The clip retargeted onto ``--humanoid`` (unchanged without it), and a report: the joint map and how
    well the retargeted bones follow the source's directions."""
    from anima.humanoid import bone_direction_cosines, humanoid_skeleton, joint_map_between, read_map_file, retarget
    from anima.humanoid.joint_map import format_map

    if not args.humanoid:
        return motion, None
    target = humanoid_skeleton(args.humanoid, motion)
    if args.joint_map:
        mapping, src, dst = read_map_file(args.joint_map), None, None
    else:
        mapping, src, dst = joint_map_between(motion.skeleton, target)
    moved = retarget(motion, target, mapping)
    cosines = bone_direction_cosines(motion, moved, mapping)
    worst = min(cosines, key=cosines.get) if cosines else "-"
    report = [format_map(mapping, src, dst, target),
              f"retargeted onto {args.humanoid}: {target.num_joints} joints, {target.num_dofs} hinges",
              f"bone directions vs source: mean cosine {np.mean(list(cosines.values())):.4f} over {len(cosines)} "
              f"bones, lowest {cosines.get(worst, float('nan')):.4f} ({worst})"]
    return moved, "\n".join(report)


def _add_reader_flags(p: argparse.ArgumentParser) -> None:
    from anima.motion.units import UNITS

    p.add_argument("--unit", choices=sorted(UNITS), help="the file's length unit (default: inferred for BVH and "
                   ".npy from a human standing height; CMU units for ASF/AMC, meters for DeepMimic)")
    p.add_argument("--humanoid", help="retarget onto this humanoid: a preset (cmu08, cmu08-full, deepmimic) or "
                   "auto (cmu08 for CMU ASF clips, else the clip's own skeleton)")
    p.add_argument("--joint-map", type=Path, help="YAML file of target joint: source joint pairs (with --humanoid)")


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
    source = m.source
    if source is not None:
        unit = f"{source.unit} (inferred from the standing height)" if source.unit_inferred else source.unit
        lines |= {"format": source.format, "unit": unit, "height": f"{source.height_m:.3f} m"}
    for key, value in lines.items():
        print(f"{key}: {value}")
    for note in source.notes if source is not None else ():
        print(f"note: {note}")
    if args.humanoid:
        print(_on_humanoid(m, args)[1])
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from anima.motion.replay import replay

    m, _ = _on_humanoid(_load(args), args)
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

    p = sub.add_parser("info", help="print a clip's frames, fps, duration, joints, DoFs",
                       epilog="example: anima info 02_01.amc --skeleton 08.asf")
    p.add_argument("path", nargs="?", help="motion file (.amc, .bvh, .npy, DeepMimic .txt); default: shipped CMU walk")
    p.add_argument("--skeleton", help="ASF for an AMC, or a DeepMimic character file")
    _add_reader_flags(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("replay", help="render a clip kinematically on its humanoid to MP4 / PNG",
                       epilog="example: anima replay -o walk.mp4 --camera track")
    p.add_argument("path", nargs="?", help="motion file; default: shipped CMU walk 02_01 on subject 08")
    p.add_argument("--skeleton", help="ASF for an AMC, or a DeepMimic character file")
    _add_reader_flags(p)
    p.add_argument("-o", "--output", type=Path, help="output MP4")
    p.add_argument("--png", type=Path, help="also write a PNG snapshot of the middle frame")
    p.add_argument("--fps", type=float, default=30.0, help="video frame rate (the clip is resampled)")
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    add_camera_flags(p)
    p.set_defaults(func=cmd_replay)
