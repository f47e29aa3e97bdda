"""A real browser opens the viewer's page (served on 127.0.0.1) and the screenshots show the humanoid."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from tests.view.browser import Browser, chromium

SCENE_WAIT_S = 40.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def body_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of the humanoid's skin-coloured pixels: red above green above blue, and not the saturated
    orange of the page's own warning badge (blue under 50 or red-blue over 140)."""
    r, g, b = (image[..., c].astype(int) for c in range(3))
    return (r > g + 30) & (g > b + 15) & (r > 120) & (b >= 50) & (r - b <= 140)


def _wait_for_body(browser: Browser, min_pixels: int) -> np.ndarray:
    deadline = time.monotonic() + SCENE_WAIT_S
    while True:
        shot = browser.screenshot()
        if body_pixels(shot).sum() >= min_pixels or time.monotonic() > deadline:
            return shot
        time.sleep(0.5)


def test_body_pixels_hand_example():
    image = np.full((4, 4, 3), 255, np.uint8)  # a blank white canvas
    image[1, 2] = (210, 140, 100)  # skin
    image[2, 2] = (90, 150, 240)  # blue reference
    image[3, 0] = (242, 127, 24)  # the warning badge's orange
    assert body_pixels(image).tolist() == [[False] * 4, [False, False, True, False], [False] * 4, [False] * 4]


@pytest.mark.slow  # a browser with a software WebGL (docs/results/view.md has its timings)
@pytest.mark.skipif(chromium() is None, reason="chromium not installed (.ci/run installs it)")
def test_page_shows_the_scene_and_follows_the_frame(walk):
    from anima.view.sources import clip_scene
    from anima.view.viewer import Viewer

    scene = clip_scene(walk.slice(0, 240))  # 2 s of walking, ~1.7 m of travel
    viewer = Viewer(scene, port=_free_port())
    viewer.pause()  # the test picks the frames
    browser = Browser(chromium())
    try:
        browser.open(viewer.url)
        first = _wait_for_body(browser, min_pixels=200)
        first_mask = body_pixels(first)
        assert first_mask.sum() >= 200, "no humanoid on the page"
        assert first.std() > 10  # not a blank canvas
        viewer.seek(scene.frames // 2)  # ~0.8 m further along, still clear of the control panel
        deadline = time.monotonic() + SCENE_WAIT_S
        while True:
            last = browser.screenshot()
            last_mask = body_pixels(last)
            moved = abs(np.argwhere(last_mask)[:, 1].mean() - np.argwhere(first_mask)[:, 1].mean()) \
                if last_mask.sum() >= 200 else 0.0
            if moved > 20 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert moved > 20, "the humanoid did not move on the page between the first and the middle frame"
        assert np.abs(last.astype(int) - first.astype(int)).mean() > 0.5
    finally:
        browser.close()
        viewer.stop()
