"""``anima glamr run`` video: the world view (ground truth grey, estimate coloured) beside the camera view
(2D keypoints and the crop window), with hidden frames marked. Eval code never imports this module."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.glamr.benchmark import Sequence
from anima.glamr.pipeline import Result

BONES_17 = ((0, 1), (1, 2), (2, 3), (0, 4), (4, 5), (5, 6), (0, 7), (7, 8), (8, 9), (9, 10), (8, 11), (11, 12),
            (12, 13), (8, 14), (14, 15), (15, 16))


def write_sequence_video(path: str | Path, seq: Sequence, res: Result, title: str = "", fps: float | None = None
                         ) -> None:
    """Render sample 0 of ``res`` beside the ground truth and the camera view to ``path`` (mp4), atomically."""
    import imageio.v2 as imageio
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from anima.atomic import atomic_path
    from anima.metrics.glamr import heading_align

    est = heading_align(seq.eval_joints(res.root_pos[0], res.root_quat[0], res.angles[0]), res.root_quat[0])
    gt = heading_align(seq["gt_joints"].astype(np.float64), seq["gt_root_quat"].astype(np.float64))
    lo = np.minimum(est.min((0, 1)), gt.min((0, 1))) - 0.5
    hi = np.maximum(est.max((0, 1)), gt.max((0, 1))) + 0.5
    w, h = seq["image_size"]
    fig = plt.figure(figsize=(10, 5), dpi=80)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    with atomic_path(path) as tmp, imageio.get_writer(tmp, fps=fps or seq.fps, macro_block_size=8) as writer:
        for t in range(seq.num_frames):
            hidden = not seq["visible"][t]
            ax3.cla()
            ax2.cla()
            for a, b in BONES_17:
                ax3.plot(*gt[t, [a, b]].T, color="0.6")
                ax3.plot(*est[t, [a, b]].T, color="tab:red" if hidden else "tab:blue")
            ax3.plot(*gt[: t + 1, 0].T, color="0.6", lw=0.8)
            ax3.plot(*est[: t + 1, 0].T, color="tab:blue", lw=0.8)
            ax3.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(0, max(2.0, hi[2])), title="world (grey: truth)")
            kp, conf = seq["kp2d"][t], seq["kp2d_conf"][t]
            x0, y0, x1, y1 = seq["crop"][t]
            ax2.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="k"))
            ax2.scatter(kp[conf > 0, 0], kp[conf > 0, 1], s=8, color="tab:green")
            ax2.set(xlim=(0, w), ylim=(h, 0), aspect="equal",
                    title=f"camera, frame {t}{' HIDDEN' if hidden else ''}")
            fig.suptitle(title)
            fig.canvas.draw()
            writer.append_data(np.asarray(fig.canvas.buffer_rgba())[..., :3])
    plt.close(fig)
