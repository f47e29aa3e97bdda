"""Six frames around one restart of a saved endless-synthesis seed, as one PNG (simulated humanoid with
its reference overlaid, as in the video of ``anima synthesize -o``).

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/synth_recovery_still.py \\
        runs/synth/endless-recover-control/seed0.npz --fall 3 -o OUT.png

Frames: 20, 8 and 1 before the ``--fall``-th counted fall's restart frame, the restart, 15 and 45 after.
"""

from __future__ import annotations

import argparse

import numpy as np

import anima.render as render  # before mujoco: it picks the headless GL backend


def main() -> None:
    import mujoco

    from anima.imitate.render import scene_with_ghost
    from anima.synthesize.data import HUMANOID

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("seed_file", help="an OUT/seed{S}.npz of experiments/synth_endless.py")
    parser.add_argument("--fall", type=int, default=0, help="which counted fall (0: the first)")
    parser.add_argument("-o", "--out", required=True, help="PNG to write")
    args = parser.parse_args()
    saved = np.load(args.seed_file)
    sim, ref, falls = saved["sim_qpos"], saved["ref_qpos"], saved["fall_frames"]
    if not 0 <= args.fall < len(falls):
        parser.error(f"{args.seed_file} has {len(falls)} falls")
    frame = int(falls[args.fall])
    model, nq = scene_with_ghost(HUMANOID)
    data = mujoco.MjData(model)
    renderer = render.Renderer(model, 320, 240, distance=4.0)
    tiles = []
    for t in [frame + d for d in (-20, -8, -1, 0, 15, 45) if 0 <= frame + d < len(sim)]:
        data.qpos[:nq], data.qpos[nq:] = sim[t], ref[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        tiles.append(render.caption(renderer.render(data), f"frame {t} ({t - frame:+d})"))
    renderer.close()
    render.write_png(args.out, np.concatenate(tiles, axis=1))
    print(f"fall {args.fall} of {len(falls)}: restart at frame {frame} -> {args.out}")


if __name__ == "__main__":
    main()
