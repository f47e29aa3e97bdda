"""``anima ego run``: a head-camera video -> the body PoseReg estimates, rendered beside the input.

The input must look like the virtual head camera (:mod:`anima.ego.world`): square frames of the model's size
(64 px for the shipped weights), 30 fps. The loop runs frame by frame as a live system would: DIS flow from
the previous frame, then the CNN encoder on that one flow (batch 1); both are timed in CPU seconds of this
process. The BiLSTM and MLP then run over the whole video (offline estimation; a live system would use a
short look-ahead buffer, thesis ch. 7), and the root path is integrated from the estimated heading-frame
velocities (:func:`anima.ego.state.qpos_from_state`), starting at the origin. With ``--method tracked`` the
body shown is instead the simulated humanoid: the universal tracker following that estimate in physics, with the
value-based fail-safe (:mod:`anima.ego.tracked`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from anima.ego.dataset import FPS
from anima.ego.flow import FlowComputer
from anima.ego.posereg import Estimator
from anima.ego.state import qpos_from_state
from anima.errors import MalformedFileError

if TYPE_CHECKING:
    from anima.ego.tracked import Tracker

FPS_TOLERANCE = 0.5  # frames/s: 29.97 passes, 25 or 60 does not
VIEW_SIZE = 192  # px, each half of the output video


def read_headcam(path: str | Path, size: int) -> np.ndarray:
    """RGB frames ``[T, size, size, 3]`` of a head-camera video; wrong frame rates and sizes raise
    MalformedFileError naming the file and what it should be."""
    import imageio.v2 as imageio

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such video")
    try:
        reader = imageio.get_reader(path, format="FFMPEG")
        fps = float(reader.get_meta_data().get("fps", 0.0))
        frames = np.stack([np.asarray(f)[..., :3] for f in reader])
        reader.close()
    except (OSError, ValueError, RuntimeError) as exc:
        raise MalformedFileError(path, f"not a readable video: {exc}") from exc
    if abs(fps - FPS) > FPS_TOLERANCE:
        raise MalformedFileError(path, f"{fps:g} frames/s; the head camera runs at {FPS:g} (resample the video)")
    height, width = frames.shape[1:3]
    if (height, width) != (size, size):
        raise MalformedFileError(path, f"frames are {width}x{height} px; this model takes {size}x{size} "
                                       f"head-camera frames (fovy 90 deg, `anima ego render --size {size}`)")
    if len(frames) < 3:
        raise MalformedFileError(path, f"{len(frames)} frame(s); at least 3 are needed")
    return frames


@torch.no_grad()
def estimate_live(est: Estimator, frames: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
    """States ``[T, 75]`` of a video, with the per-frame flow and encoder CPU seconds (see the docstring)."""
    est.net.eval()
    computer, features = FlowComputer(), []
    flow_s = encode_s = 0.0
    for frame in frames:
        start = time.process_time()
        flow = computer.step(frame)
        middle = time.process_time()
        features.append(est.net.encode(est.flow_tensor(flow[None])))
        encode_s += time.process_time() - middle
        flow_s += middle - start
    start = time.process_time()
    z = est.net.decode(torch.cat(features)[None])[0].numpy()
    decode_s = time.process_time() - start
    n = len(frames)
    timing = {"flow_ms": 1e3 * flow_s / n, "encode_ms": 1e3 * encode_s / n, "decode_ms": 1e3 * decode_s / n,
              "loop_fps": n / max(flow_s + encode_s, 1e-9)}
    return z * est.stats.state_std + est.stats.state_mean, timing


def render_estimate(qpos: np.ndarray, frames: np.ndarray, out: str | Path,
                    label: str = "head camera | PoseReg estimate") -> None:
    """The input frames (scaled up) beside the estimated body on a checkered floor, one mp4 at 30 fps."""
    import mujoco

    from anima.humanoid import build_spec, load_preset
    from anima.humanoid.builder import HumanoidConfig
    from anima.render import Renderer, add_stage, camera_azimuth, caption, render_frames, write_video

    spec = build_spec(load_preset("cmu08"), HumanoidConfig(actuators=False))
    add_stage(spec)
    model = spec.compile()
    data = mujoco.MjData(model)

    def set_state(t: int) -> None:
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)

    scale = max(1, VIEW_SIZE // frames.shape[1])
    renderer = Renderer(model, VIEW_SIZE, VIEW_SIZE, distance=3.5, azimuth=camera_azimuth("side", qpos[:, :3]))
    try:
        bodies = render_frames(renderer, data, range(len(qpos)), set_state)
        pairs = (np.concatenate([_fit(np.kron(f, np.ones((scale, scale, 1), np.uint8))), body], axis=1)
                 for f, body in zip(frames, bodies, strict=True))
        write_video(out, (caption(p, label) for p in pairs), FPS)
    finally:
        renderer.close()


def _fit(image: np.ndarray) -> np.ndarray:
    """``image`` padded or cropped to VIEW_SIZE x VIEW_SIZE (black border)."""
    canvas = np.zeros((VIEW_SIZE, VIEW_SIZE, 3), np.uint8)
    h, w = min(VIEW_SIZE, image.shape[0]), min(VIEW_SIZE, image.shape[1])
    canvas[:h, :w] = image[:h, :w]
    return canvas


def run_video(est: Estimator, video: str | Path, out: str | Path, tracker: Tracker | None = None,
              threshold: float | None = None) -> dict[str, float]:
    """Estimate the body in a head-camera video and write the side-by-side mp4; returns frames and timings.

    With a ``tracker``, the body shown is the simulated humanoid following PoseReg's estimate
    (:mod:`anima.ego.tracked`, fail-safe at ``threshold``), and the timings include that tracking."""
    frames = read_headcam(video, est.net.arch.size)
    states, timing = estimate_live(est, frames)
    if tracker is None:
        render_estimate(qpos_from_state(states, FPS), frames, out)
        return {"frames": len(frames), **timing}
    from anima.ego.tracked import follow_estimate

    start = time.process_time()
    followed, watch = follow_estimate(tracker, states, FPS, Path(video).stem, threshold)
    track_s = time.process_time() - start
    n = len(frames)
    loop_s = n / timing["loop_fps"] + n * timing["decode_ms"] / 1e3 + track_s
    render_estimate(followed.sim_qpos, frames, out,
                    label=f"head camera | simulated humanoid (PoseReg + tracker), {len(followed.resets)} resets")
    return {"frames": n, **timing, "track_ms": 1e3 * track_s / n, "full_loop_fps": n / max(loop_s, 1e-9),
            "n_reset": len(followed.resets), "n_failsafe": watch.fired}
