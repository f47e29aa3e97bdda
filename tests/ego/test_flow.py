"""DIS optical flow: direction and size of a known shift."""

import numpy as np
import pytest

from anima.ego.flow import FlowComputer, flow_to_rgb, video_flow


def _texture() -> np.ndarray:
    import cv2

    noise = (np.random.default_rng(0).random((80, 80)) * 255).astype(np.uint8)
    return np.repeat(cv2.GaussianBlur(noise, (5, 5), 1.5)[..., None], 3, axis=2)


def test_flow_of_a_shift_to_the_right_and_down():
    image = _texture()
    frames = np.stack([image[8:72, 8:72], image[7:71, 6:70]])  # content moves 2 px right, 1 px down
    flow = video_flow(frames)
    assert flow.shape == (2, 64, 64, 2)
    assert not flow[0].any()  # no earlier frame
    assert np.median(flow[1, ..., 0]) == pytest.approx(2.0, abs=0.2)
    assert np.median(flow[1, ..., 1]) == pytest.approx(1.0, abs=0.2)


def test_step_refuses_a_non_rgb_frame_and_colors_motion():
    with pytest.raises(ValueError, match="RGB uint8"):
        FlowComputer().step(np.zeros((64, 64), np.uint8))
    still, moving = flow_to_rgb(np.zeros((4, 4, 2))), flow_to_rgb(np.full((4, 4, 2), 3.0))
    assert still.max() == 0 and moving.max() > 100
