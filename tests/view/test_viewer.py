import argparse
import socket

import numpy as np
import pytest

from anima.view import sources
from anima.view.viewer import Bodies, Scene, Segments, Viewer


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_revealed_polylines_grow_point_by_point():
    path = np.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]])  # one polyline of 3 points: 2 segments
    segs = sources.revealed_polylines(path, np.array([0, 1, 2, 5]))
    assert segs.shape == (4, 2, 2, 3)
    assert np.allclose(segs[0], 0)  # nothing drawn yet: both segments collapsed on the first point
    assert np.allclose(segs[1, 0], [[0, 0, 0], [1, 0, 0]]) and np.allclose(segs[1, 1], [[1, 0, 0], [1, 0, 0]])
    assert np.allclose(segs[2], segs[3]) and np.allclose(segs[2, 1], [[1, 0, 0], [2, 0, 0]])


def test_capsule_mesh_matches_mujoco_size():
    import mujoco

    from anima.view.mujoco_layers import geom_mesh, geom_poses

    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom type="plane" size="1 1 .1"/><body pos="1 2 3" euler="0 90 0">'
        '<freejoint/><geom type="capsule" size=".1 .3"/></body></worldbody></mujoco>')
    assert geom_mesh(model, 0) is None  # the plane: the viewer draws its own ground
    vertices, faces = geom_mesh(model, 1)
    assert np.allclose(vertices.min(axis=0), [-0.1, -0.1, -0.4], atol=1e-3)
    assert np.allclose(vertices.max(axis=0), [0.1, 0.1, 0.4], atol=1e-3) and faces.max() < len(vertices)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pose = geom_poses(model, data, np.array([1]))[0]
    assert np.allclose(pose[:3], [1, 2, 3])
    assert np.allclose(np.abs(pose[3:]), [np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0], atol=1e-6)


def test_force_recorder_pads_the_first_frame():
    recorder = sources.ResidualForceRecorder(env=None)
    recorder.forces = [np.array([1.0, 0, 0]), np.array([0, 2.0, 0])]
    forces = recorder.root_forces(3)
    assert np.allclose(forces, [[0, 0, 0], [1, 0, 0], [0, 2, 0]])
    assert np.allclose(recorder.root_forces(2), [[0, 0, 0], [1, 0, 0]])  # an unstable last step is dropped


def _box_layer(frames: int, start: int = 0) -> Bodies:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    poses = np.zeros((frames, 1, 7))
    poses[:, 0, 0] = np.arange(frames)  # moves 1 m along x per frame
    poses[:, 0, 3] = 1.0
    return Bodies("box", [(vertices, np.array([[0, 1, 2]]))], np.array([[200, 100, 50]], np.uint8), poses,
                  start=start)


def test_viewer_shows_frames_toggles_and_loops():
    arrows = Segments("force", np.zeros((4, 1, 2, 3)) + np.arange(4)[:, None, None, None], (255, 0, 0), arrows=True)
    late = _box_layer(2, start=2)
    late.name = "late"
    scene = Scene("test", [_box_layer(4), arrows, late], fps=10.0)
    viewer = Viewer(scene, port=_free_port())
    try:
        box, force, late_box = (h[0] for h in viewer._handles)
        assert scene.frames == 4 and viewer.url.startswith("http://127.0.0.1:")
        viewer.seek(2)
        assert np.allclose(box.position, [2, 0, 0]) and np.allclose(force.points, 2)
        assert late_box.visible and np.allclose(late_box.position, [0, 0, 0])  # its own frame 0
        viewer.seek(1)
        assert not late_box.visible and viewer._slider.value == 1
        viewer._toggles[0].value = False
        viewer.show(3)
        assert not box.visible and np.allclose(force.points, 3)
        viewer._toggles[0].value = True
        viewer.step(0.25)  # 2.5 frames at 10 fps from frame 1 -> frame 3
        assert viewer.current_frame == 3 and box.visible
        viewer.step(0.1)  # past the end: back to frame 0
        assert viewer.current_frame == 0
        viewer.pause()
        viewer.step(1.0)
        assert viewer.current_frame == 0
    finally:
        viewer.stop()


def test_view_dispatch(monkeypatch, tmp_path):
    from anima.view.commands import build_scene

    calls = []
    for name in ("clip_scene", "run_scene", "traj_scene", "forecast_scene", "design_scene"):
        monkeypatch.setattr(sources, name, lambda *a, _n=name, **k: calls.append((_n, a, k)) or _n)
    monkeypatch.setattr("anima.motion.load_motion", lambda path, skeleton=None: ("motion", path.name, skeleton))
    clip = tmp_path / "walk.amc"
    clip.write_text("")

    def args(**kw):
        base = dict(target=None, what=None, skeleton=None, offset=1.0, scene=None, dataset="humaneva", model="dlow",
                    run=None, samples=20, show=10, index=0, method="transform2act", seed=0)
        return argparse.Namespace(**{**base, **kw})

    assert build_scene(args()) == "run_scene" and calls[-1][1] == ("walk",)
    assert build_scene(args(target=str(clip), skeleton="08.asf")) == "clip_scene"
    assert calls[-1][1] == (("motion", "walk.amc", "08.asf"),)
    assert build_scene(args(target="traj", scene="eth")) == "traj_scene"
    assert build_scene(args(target="design", what="swimmer")) == "design_scene"
    assert build_scene(args(target="forecast", dataset="cmu")) == "forecast_scene" and calls[-1][1][0] == "cmu"
    with pytest.raises(FileNotFoundError, match="--scene"):
        build_scene(args(target="traj"))
    with pytest.raises(FileNotFoundError, match="ENV name or a RUN"):
        build_scene(args(target="design"))


@pytest.mark.slow  # builds the imitation env and rolls it out
def test_policy_scene_arrows_show_the_residual_force():
    import torch

    from anima.imitate.config import ImitateConfig
    from anima.rl import GaussianMLPPolicy
    from anima.sim.imitation import ImitationEnv

    torch.manual_seed(0)
    cfg = ImitateConfig()
    env = ImitationEnv(cfg.env_config())
    policy = GaussianMLPPolicy(env.observation_space.shape[0], env.action_space.shape[0], hidden=(8,),
                               value_hidden=(8,))
    env.close()
    last = policy.actor[-1]
    with torch.no_grad():  # every action 1: hinge targets +1 rad, residual force 100 N on each axis
        last.weight.zero_()
        last.bias.fill_(1.0)
    scene = sources.policy_scene(cfg, policy, "constant", offset=1.5)
    sim, ref, force = scene.layers
    assert (sim.name, ref.name, force.name) == ("simulation", "reference", "residual force")
    assert sim.frames == ref.frames == force.frames == scene.frames >= 2
    assert ref.opacity < 1 and len(sim.meshes) == len(ref.meshes)
    sideways = ref.poses[0, :, 1].mean() - sim.poses[0, :, 1].mean()
    assert sideways == pytest.approx(1.5, abs=0.05)  # the reference stands offset, both start on frame 0
    assert np.allclose(force.points[0, 0, 0], force.points[0, 0, 1])  # no force before the first step
    lengths = np.linalg.norm(force.points[1:, 0, 1] - force.points[1:, 0, 0], axis=-1)
    assert np.allclose(lengths, np.sqrt(3) * 100 * sources.FORCE_ARROW_M_PER_N, rtol=0.02)


@pytest.mark.slow  # loads torch, the eth test split and the shipped checkpoint
def test_traj_scene_reveals_paths_frame_by_frame(data_dir):
    scene = sources.traj_scene("eth", samples=3)
    observed, truth, predictions, people = scene.layers
    assert scene.frames == 20 and scene.fps == 2.5
    n = len(people.points[0])
    assert predictions.points.shape[1] == 3 * n * 12 and truth.points.shape[1] == n * 12
    assert np.allclose(np.ptp(observed.points[0], axis=1), 0)  # frame 0: no observed step drawn yet
    assert not np.allclose(np.ptp(observed.points[7], axis=1), 0)
    assert np.allclose(np.ptp(predictions.points[7], axis=1), 0)  # predictions start after the 8th frame
    assert not np.allclose(np.ptp(predictions.points[19], axis=1), 0)
    assert np.allclose(truth.points[19, 11::12, 1, :2], people.points[19, :, 0, :2])  # poles at the true end
