import imageio.v3 as iio
import numpy as np
import pytest

from anima.motion.replay import replay
from anima.render import Renderer, add_stage, camera_azimuth, caption


def test_replay_writes_mp4_with_expected_frames(walk, tmp_path):
    clip = walk.slice(0, 121)  # 1 s at 120 Hz -> 31 frames at 30 Hz
    out, png = tmp_path / "walk.mp4", tmp_path / "walk.png"
    stats = replay(clip, out, fps=30, png=png)
    assert stats["frames"] == 31
    frames = iio.imread(out, plugin="pyav") if _has_pyav() else np.stack(list(iio.imiter(out)))
    assert frames.shape == (31, 240, 320, 3)
    assert frames.std() > 5  # not a blank video
    assert iio.imread(png).shape == (240, 320, 3)


def _has_pyav():
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def test_failed_render_leaves_no_file(walk, tmp_path, monkeypatch):
    import anima.render as render

    def boom(*args, **kwargs):
        raise RuntimeError("encoder died")

    out = tmp_path / "x.mp4"
    monkeypatch.setattr(render.Renderer, "render", boom)
    with pytest.raises(RuntimeError):
        replay(walk.slice(0, 20), out)
    assert list(tmp_path.iterdir()) == []


def test_camera_azimuth_hand_examples():
    along_x = np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    along_y = np.array([[0.0, 0.0, 1.0], [0.0, 2.0, 1.0]])
    assert camera_azimuth("side", along_x) == pytest.approx(90.0)
    assert camera_azimuth("front", along_x) == pytest.approx(180.0)
    assert camera_azimuth("track", along_x) == pytest.approx(45.0)
    assert camera_azimuth("side", along_y) == pytest.approx(180.0)
    assert camera_azimuth("side", along_y[:, :2] * 0.1) == pytest.approx(90.0)  # barely moves: default heading
    with pytest.raises(ValueError, match="top"):
        camera_azimuth("top", along_x)


def test_caption_draws_only_in_the_corner_and_depends_on_text():
    frame = np.full((120, 160, 3), 40, np.uint8)
    one, two = caption(frame, "walk  frame 1/9"), caption(frame, "walk  frame 2/9")
    assert one.shape == frame.shape and one.dtype == np.uint8
    assert (one[:20, :60] != 40).any()
    assert (one[60:] == 40).all() and (one[:, 120:] == 40).all()
    assert (one != two).any()
    assert (frame == 40).all()  # the input is left alone


def _ball_model():
    import mujoco

    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1], material="grid")
    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=64, height=64)
    mat = spec.add_material(name="grid")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0.3, 0.3, -1],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    body = spec.worldbody.add_body(pos=[0, 0, 1])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.3, 0, 0], rgba=[0.9, 0.5, 0.3, 1])
    add_stage(spec)
    return spec.compile()


def test_stage_adds_sky_uniform_floor_and_shadows_change_the_frame():
    import mujoco

    model = _ball_model()
    assert mujoco.mjtTexture.mjTEXTURE_SKYBOX in list(model.tex_type)
    assert model.mat_texuniform.all() and model.light_castshadow.all()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    frames = {}
    for shadows in (False, True):
        renderer = Renderer(model, 160, 120, distance=3.0, elevation=-30.0, shadows=shadows)
        frames[shadows] = renderer.render(data).astype(float)
        renderer.close()
    renderer = Renderer(model, 160, 120, distance=3.0, elevation=10.0, shadows=False)  # looking up: sky
    sky = renderer.render(data)[:10].astype(float)
    renderer.close()
    assert sky.mean() > 150 and sky[..., 2].mean() > sky[..., 0].mean() + 20  # light blue, not black
    assert np.abs(frames[True] - frames[False]).max() > 30  # the shadow darkens part of the floor


def test_track_camera_turns_with_the_travel_direction():
    import mujoco

    model = _ball_model()
    data = mujoco.MjData(model)
    renderer = Renderer(model, 64, 48, azimuth=45.0, follow_heading=True, shadows=False)
    for x in np.linspace(0, 1, 10):  # along +x: the starting angle is kept
        data.qpos[0] = x
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        renderer.render(data)
    assert renderer.camera.azimuth == pytest.approx(45.0, abs=1e-6)
    for y in np.linspace(0, 8, 80):  # then along +y: it turns by ~90 degrees
        data.qpos[1] = y
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        renderer.render(data)
    renderer.close()
    assert renderer.camera.azimuth == pytest.approx(135.0, abs=3.0)
