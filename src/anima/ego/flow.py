"""Optical flow of head-camera video with OpenCV's DIS (dense inverse search, the ``FAST`` preset).

``video_flow(frames)[t]`` is the flow from frame ``t - 1`` to frame ``t`` on the grayscale images, in pixels
(channel 0 along the image x axis, to the right; channel 1 along y, down), so a point at ``(x, y)`` in frame
``t - 1`` is at ``(x, y) + flow[t, y, x]`` in frame ``t``. ``flow[0]`` is zero (there is no earlier frame).
"""

from __future__ import annotations

import numpy as np


class FlowComputer:
    """Reusable DIS flow, one frame at a time (the estimation loop) or over a whole video."""

    def __init__(self) -> None:
        import cv2

        self._cv2 = cv2
        self._dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
        self._previous: np.ndarray | None = None

    def _gray(self, frame: np.ndarray) -> np.ndarray:
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"expected an RGB uint8 frame [H, W, 3], got {frame.dtype} {frame.shape}")
        return self._cv2.cvtColor(frame, self._cv2.COLOR_RGB2GRAY)

    def step(self, frame: np.ndarray) -> np.ndarray:
        """The flow ``[H, W, 2]`` float32 from the previous frame given to this one (zero for the first)."""
        gray = self._gray(frame)
        if self._previous is None or self._previous.shape != gray.shape:
            flow = np.zeros((*gray.shape, 2), np.float32)
        else:
            flow = self._dis.calc(self._previous, gray, None)
        self._previous = gray
        return flow


def video_flow(frames: np.ndarray) -> np.ndarray:
    """Flow ``[T, H, W, 2]`` float32 of RGB frames ``[T, H, W, 3]`` uint8 (see the module docstring)."""
    computer = FlowComputer()
    return np.stack([computer.step(f) for f in frames])


def flow_to_rgb(flow: np.ndarray, max_px: float = 4.0) -> np.ndarray:
    """A color picture ``[H, W, 3]`` uint8 of one flow field: hue = direction, brightness = speed."""
    import cv2

    magnitude, angle = cv2.cartToPolar(flow[..., 0].astype(np.float32), flow[..., 1].astype(np.float32))
    hsv = np.zeros((*flow.shape[:2], 3), np.uint8)
    hsv[..., 0] = (angle * 90 / np.pi).astype(np.uint8)  # OpenCV hue is 0..180
    hsv[..., 1] = 255
    hsv[..., 2] = np.clip(magnitude / max_px * 255, 0, 255).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
