"""Camera projection and recovery: DLT + refinement find a known camera; the cache refits on changed data."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anima.glamr.geometry import project
from anima.perceive.cameras import (
    decompose_projection,
    dlt,
    fit_camera,
    humaneva_cameras,
    reprojection_error_px,
)

from .conftest import synthetic_cameras


@pytest.fixture
def points() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform([-1.0, -1.0, 0.0], [1.5, 1.0, 1.8], (600, 3))


def test_pinhole_projection_matches_the_glamr_convention(points):
    cam = synthetic_cameras()[0]
    pinhole = type(cam)(cam.K, cam.R, cam.t)
    expected = project(points[None], cam.R[None], cam.t[None], cam.K)[0]
    np.testing.assert_allclose(pinhole.project(points), expected, atol=1e-9)


def test_normalized_inverts_the_distorted_projection(points):
    cam = synthetic_cameras()[1]
    ab = cam.normalized(cam.project(points))
    xc = cam.to_camera(points)
    np.testing.assert_allclose(ab, xc[:, :2] / xc[:, 2:], atol=1e-7)
    np.testing.assert_allclose(cam.to_world(xc), points, atol=1e-12)


def test_decompose_projection_recovers_k_r_t_from_any_scale(points):
    cam = synthetic_cameras()[2]
    p = -3.7 * cam.K @ np.c_[cam.R, cam.t]
    k, r, t = decompose_projection(p)
    np.testing.assert_allclose(k, cam.K, atol=1e-9)
    np.testing.assert_allclose(r, cam.R, atol=1e-9)
    np.testing.assert_allclose(t, cam.t, atol=1e-9)


def test_dlt_is_exact_on_a_pinhole_camera(points):
    cam = synthetic_cameras()[0]
    pinhole = type(cam)(cam.K, cam.R, cam.t)
    p = dlt(points, pinhole.project(points))
    k, _, t = decompose_projection(p)
    np.testing.assert_allclose(k, cam.K, atol=1e-6)
    np.testing.assert_allclose(t, cam.t, atol=1e-8)


def test_fit_recovers_a_distorted_camera_only_with_distortion(points):
    cam = synthetic_cameras()[1]
    pixels = cam.project(points) + np.random.default_rng(1).normal(0.0, 0.5, (len(points), 2))
    full = fit_camera(points, pixels, cam.size, distortion=True)
    pinhole = fit_camera(points, pixels, cam.size, distortion=False)
    assert reprojection_error_px(full, points, pixels) == pytest.approx(0.5 * np.sqrt(np.pi / 2), rel=0.1)
    assert reprojection_error_px(pinhole, points, pixels) > 1.5 * reprojection_error_px(full, points, pixels)
    np.testing.assert_allclose(full.center, cam.center, atol=0.02)
    np.testing.assert_allclose(full.dist, cam.dist, atol=0.05)


def test_humaneva_cameras_fit_cache_and_refit_on_changed_data(humaneva_folder, tmp_path):
    cache = tmp_path / "cams.json"
    fitted = humaneva_cameras(humaneva_folder, cache)
    assert sorted(fitted["cameras"]) == [f"S{s}/C{c}" for s in (1, 2, 3) for c in (1, 2, 3)]
    for name, err in fitted["errors"].items():
        assert err["full_train"] < 0.05 and err["full_validate"] < 0.05, name  # noise-free synthetic pairs
    truth = synthetic_cameras()[1]
    np.testing.assert_allclose(fitted["cameras"]["S2/C2"].K, truth.K, atol=0.5)
    saved = json.loads(cache.read_text())
    saved["errors"]["S1/C1"]["full_train"] = 123.0  # a marker: a cache hit returns it unchanged
    cache.write_text(json.dumps(saved))
    assert humaneva_cameras(humaneva_folder, cache)["errors"]["S1/C1"]["full_train"] == 123.0
    with open(humaneva_folder / "data_3d_humaneva15.npz", "ab") as f:
        f.write(b"\0")  # a changed data file (still a readable zip) must refit
    assert humaneva_cameras(humaneva_folder, cache)["errors"]["S1/C1"]["full_train"] < 0.05
