"""``anima view``: interactive 3D in the browser.

``anima view [RUN|PRETRAINED|CLIP]`` (default: the shipped walk policy), ``anima view traj --scene S``,
``anima view forecast --dataset D``, ``anima view design ENV|RUN``. Frames are computed first (progress
bar), then the page at http://HOST:PORT plays them until Ctrl-C.
"""

from __future__ import annotations

import argparse
from pathlib import Path

MOTION_SUFFIXES = (".amc", ".bvh", ".txt", ".npy")
KINDS = ("traj", "forecast", "design")


def build_scene(args: argparse.Namespace):
    """The :class:`~anima.view.viewer.Scene` that ``args`` asks for."""
    from anima.view import sources

    if args.target == "traj":
        if not args.scene:
            raise FileNotFoundError("anima view traj needs --scene (eth, hotel, univ, zara1, zara2)")
        return sources.traj_scene(args.scene, Path(args.run) if args.run else None, samples=args.samples,
                                  window=args.index, seed=args.seed)
    if args.target == "forecast":
        return sources.forecast_scene(args.dataset, args.model, args.run, window=args.index, show=args.show,
                                      seed=args.seed)
    if args.target == "design":
        if not args.what:
            raise FileNotFoundError("anima view design needs an ENV name or a RUN folder")
        return sources.design_scene(args.what, args.method, seed=args.seed)
    target = args.target or "walk"
    path = Path(target)
    if path.is_file() and path.suffix.lower() in MOTION_SUFFIXES:
        from anima.motion import load_motion

        return sources.clip_scene(load_motion(path, skeleton=args.skeleton))
    return sources.run_scene(target, offset=args.offset)


def _view(args: argparse.Namespace) -> int:
    from anima.view.viewer import Viewer

    scene = build_scene(args)
    viewer = Viewer(scene, host=args.host, port=args.port)
    print(f"anima view: {scene.title}\n  open {viewer.url} in a browser (Ctrl-C stops)", flush=True)
    try:
        viewer.run()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="interactive 3D in the browser: a policy, a clip, traj/forecast/design results",
                       epilog="example: anima view walk   (then open http://127.0.0.1:8080)")
    p.add_argument("target", nargs="?", default=None,
                   help="RUN folder, shipped policy name or clip file; or traj, forecast, design [default: walk]")
    p.add_argument("what", nargs="?", default=None, help="after design: an ENV name or a RUN folder")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--skeleton", help="ASF for an AMC clip, or a DeepMimic character file")
    p.add_argument("--offset", type=float, default=1.0, help="policy: reference shifted sideways (m); 0 = overlaid")
    p.add_argument("--scene", help="traj: eth, hotel, univ, zara1 or zara2")
    p.add_argument("--dataset", default="humaneva", choices=("humaneva", "cmu"), help="forecast: the data set")
    p.add_argument("--model", default="dlow", choices=("cvae", "dsf", "dlow"), help="forecast: the model")
    p.add_argument("--run", default=None, help="traj/forecast: run folder or checkpoint [default: the shipped one]")
    p.add_argument("--samples", type=int, default=20, help="traj: K predictions per person")
    p.add_argument("--show", type=int, default=10, help="forecast: futures shown")
    p.add_argument("--index", type=int, default=0, help="traj/forecast: which test window")
    p.add_argument("--method", default="transform2act", help="design: which shipped method, for an ENV name")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_view)
