"""What ``anima view`` shows, computed up front: a clip, an imitation policy's rollout, trajectory
forecasts, motion forecasts, a design. Each function returns a :class:`~anima.view.viewer.Scene`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from anima.view.viewer import Scene, Segments

VIEW_FPS = 30.0
FORCE_ARROW_M_PER_N = 1.0 / 300.0  # a 300 N residual force is drawn 1 m long
SIM_RGB, REF_RGB, FORCE_RGB = (230, 140, 90), (90, 150, 240), (220, 40, 40)


def clip_scene(motion, fps: float = VIEW_FPS) -> Scene:
    """A clip played kinematically on the humanoid built from its own skeleton."""
    from anima.humanoid import build_spec, ground, motion_to_qpos
    from anima.view.mujoco_layers import body_layers, geoms_of_bodies

    motion = ground(motion.resample(fps), clearance=0.04)
    model = build_spec(motion.skeleton).compile()
    qpos = motion_to_qpos(motion)

    def set_state(data, t: int) -> None:
        data.qpos[:] = qpos[t]

    layers = body_layers(model, len(qpos), set_state, {"clip": (geoms_of_bodies(model, lambda _: True), 1.0)})
    return Scene(f"{motion.name} ({len(qpos)} frames at {fps:g} fps)", layers, fps, look_at=_center(qpos[:, :3]),
                 camera_offset=_side_on(qpos[:, :3]))


def run_scene(run: str, offset: float = 1.0) -> Scene:
    """An imitation policy (run folder, checkpoint or shipped name): see :func:`policy_scene`."""
    from anima.imitate.runs import load_run

    cfg, policy, _ = load_run(run)
    return policy_scene(cfg, policy, str(run), offset)


def policy_scene(cfg, policy, name: str, offset: float = 1.0) -> Scene:
    """``policy`` rolled out once from the clip's first frame with :func:`anima.imitate.evaluate.run_episode`:
    the simulated humanoid, its reference (``offset`` m to the side) and the residual force on the root as
    an arrow."""
    from anima.imitate.evaluate import run_episode
    from anima.imitate.render import scene_with_ghost
    from anima.sim.imitation import ImitationEnv
    from anima.view.mujoco_layers import body_layers, geoms_of_bodies

    env = ResidualForceRecorder(ImitationEnv(cfg.env_config()))
    episode = run_episode(policy, env)
    env.close()
    model, nq = scene_with_ghost(cfg)
    sim_q, ref_q = episode.sim_qpos, episode.ref_qpos.copy()
    ref_q[:, 1] += offset

    def set_state(data, t: int) -> None:
        data.qpos[:nq], data.qpos[nq:] = sim_q[t], ref_q[t]

    groups = {"simulation": (geoms_of_bodies(model, lambda b: not b.startswith("ref_")), 1.0),
              "reference": (geoms_of_bodies(model, lambda b: b.startswith("ref_")), 0.45)}
    layers = body_layers(model, len(sim_q), set_state, groups, desc="rollout frames")
    forces = env.root_forces(len(sim_q))
    arrows = np.stack([sim_q[:, :3], sim_q[:, :3] + forces * FORCE_ARROW_M_PER_N], axis=1)[:, None]
    layers.append(Segments("residual force", arrows, FORCE_RGB, thickness=0.015, arrows=True))
    outcome = "fell" if episode.fell else "tracked the whole clip"
    return Scene(f"{name}: {Path(cfg.clip).stem}, rfc={cfg.rfc} ({outcome}, {len(sim_q)} frames)", layers, VIEW_FPS,
                 look_at=_center(sim_q[:, :3]), camera_offset=_side_on(sim_q[:, :3]))


class ResidualForceRecorder:
    """An ImitationEnv that also keeps, after every step, the net residual force in world coordinates: the
    implicit root force (the free joint's linear generalized force) plus the explicit per-body forces.
    Everything else is the wrapped env's."""

    def __init__(self, env):
        self.env = env
        self.forces: list[np.ndarray] = []

    def __getattr__(self, name: str):
        return getattr(self.env, name)

    def step(self, action):
        result = self.env.step(action)
        physics = self.env.vec.physics
        self.forces.append(physics.qfrc_applied[0, :3] + physics.xfrc_applied[0, :, :3].sum(axis=0))
        return result

    def root_forces(self, frames: int) -> np.ndarray:
        """[frames, 3]: none at the first frame (before any step), then one per step."""
        forces = np.zeros((frames, 3))
        steps = np.array(self.forces[:frames - 1]).reshape(-1, 3)
        forces[1:1 + len(steps)] = steps
        return forces


def _side_on(path: np.ndarray, height: float = 1.2) -> np.ndarray:
    """Camera offset from the look-at point: square to the root's overall travel, far enough to see all of it
    (the same side as :func:`anima.render.camera_azimuth`'s side view)."""
    from anima.render import camera_azimuth

    azimuth = np.radians(camera_azimuth("side", path))  # the direction the camera looks in
    distance = 3.0 + 0.8 * float(np.linalg.norm(np.ptp(path[:, :2], axis=0)))
    return np.array([-np.cos(azimuth) * distance, -np.sin(azimuth) * distance, height])


def _center(path: np.ndarray) -> np.ndarray:
    """Where the camera looks: the middle of the root's path, at about hip height."""
    middle = (path.min(axis=0) + path.max(axis=0)) / 2
    return np.array([middle[0], middle[1], 0.9])


def _palette(count: int) -> np.ndarray:
    """``count`` distinct RGB uint8 colours (matplotlib's tab10, repeated)."""
    from matplotlib import colormaps

    return (np.array(colormaps["tab10"](np.arange(count) % 10))[:, :3] * 255).astype(np.uint8)


def revealed_polylines(paths: np.ndarray, upto: np.ndarray) -> np.ndarray:
    """Segments [T, P * (L - 1), 2, 3] of polylines ``paths`` [P, L, 3] drawn up to point ``upto[t]`` at frame
    t; the segments not reached yet collapse onto the last drawn point (so every frame has the same count)."""
    count, length = paths.shape[:2]
    frames = []
    for last in upto:
        last = int(np.clip(last, 0, length - 1))
        shown = paths.copy()
        shown[:, last + 1:] = shown[:, last:last + 1]
        frames.append(np.stack([shown[:, :-1], shown[:, 1:]], axis=2).reshape(count * (length - 1), 2, 3))
    return np.array(frames)


def _lift(xy: np.ndarray, height: float = 0.02) -> np.ndarray:
    """Ground-plane points [..., 2] -> [..., 3] just above the ground."""
    return np.concatenate([xy, np.full((*xy.shape[:-1], 1), height)], axis=-1)


def traj_scene(scene: str, run: Path | None = None, samples: int = 20, window: int = 0, seed: int = 0) -> Scene:
    """One test window of an ETH/UCY scene: observed paths, the true future, ``samples`` predictions per agent
    (AgentFormer, :func:`anima.traj.inference.load_forecast`), and the people as poles, frame by frame."""
    import torch

    from anima.traj.batching import collate
    from anima.traj.commands import resolve_checkpoint
    from anima.traj.data import load_split
    from anima.traj.inference import load_forecast
    from anima.traj.viz import pick_windows

    torch.set_num_threads(1)
    windows = pick_windows(load_split(scene, "test"), window + 1)
    if window >= len(windows):
        raise ValueError(f"--index {window}: the {scene} test split has {len(windows)} windows")
    w = windows[window]
    batch = collate([w], with_future=False)
    with torch.no_grad():
        pred = load_forecast(resolve_checkpoint(run, scene), seed=seed)(batch.obs, batch.valid, samples)[:, 0].numpy()
    n, obs_len, pred_len = w.num_agents, w.obs.shape[1], w.fut.shape[1]
    frames = obs_len + pred_len
    t = np.arange(frames)
    colors = _palette(n)
    past = revealed_polylines(_lift(w.obs), t)
    future_paths = _lift(np.concatenate([w.obs[:, -1:], w.fut], axis=1))  # starts where the past ends
    future = revealed_polylines(future_paths, t - obs_len + 1)
    predicted = _lift(np.concatenate([np.broadcast_to(w.obs[None, :, -1:], (samples, n, 1, 2)), pred], axis=2))
    predictions = revealed_polylines(predicted.reshape(samples * n, pred_len + 1, 3), t - obs_len + 1)
    where = np.concatenate([w.obs, w.fut], axis=1)  # [N, frames, 2]
    poles = np.stack([_lift(where), _lift(where) + np.array([0, 0, 1.6])], axis=2).transpose(1, 0, 2, 3)
    layers = [Segments("observed", past, np.repeat(colors, obs_len - 1, axis=0), thickness=0.05),
              Segments("ground truth", future, np.repeat(colors, pred_len, axis=0), thickness=0.05),
              Segments(f"predictions (K={samples})", predictions, np.tile(np.repeat(colors, pred_len, axis=0),
                                                                         (samples, 1)), thickness=0.015),
              Segments("people", poles, colors, thickness=0.12)]
    center = np.append(where.reshape(-1, 2).mean(axis=0), 0.0)
    return Scene(f"{scene} test, {w.source} frame {w.start_frame:g}: {n} people, K={samples}", layers, 2.5,
                 look_at=center, camera_offset=np.array([0.0, -8.0, 10.0]))


def forecast_scene(dataset: str = "humaneva", model: str = "dlow", run: str | None = None, window: int = 0,
                   show: int = 10, seed: int = 0) -> Scene:
    """The K futures of one test window as skeletons in a row, each continuing the same observed past; the
    ground truth first (at x = 0)."""
    import argparse

    import torch

    from anima.forecast.commands import _load as load_forecaster
    from anima.forecast.data import joints_from_pose_vectors, load_dataset

    torch.set_num_threads(1)
    forecaster, _ = load_forecaster(argparse.Namespace(dataset=dataset, model=model, run=run))
    data = load_dataset(dataset)
    if not 0 <= window < len(data.test_windows):
        raise ValueError(f"--index must be in [0, {len(data.test_windows)})")
    spec, clip = data.spec, data.test_windows[window]
    k = forecaster.budget or show
    futures = forecaster.predict(clip[None, :spec.t_his], k, torch.Generator().manual_seed(seed))[0].numpy()[:show]
    truth = joints_from_pose_vectors(clip)  # [T, J, 3]
    past = np.broadcast_to(truth[None, :spec.t_his], (len(futures), *truth[:spec.t_his].shape))
    samples = np.concatenate([past, joints_from_pose_vectors(futures)], axis=1)  # [K, T, J, 3]
    lowest = min(truth[..., 2].min(), samples[..., 2].min())
    spacing = 1.2 * float(np.ptp(truth[..., 0]) + 0.5)
    bones = [(j, p) for j, p in enumerate(spec.parents) if p >= 0]

    def segments(joints: np.ndarray, x: float) -> np.ndarray:  # [T, J, 3] -> [T, B, 2, 3]
        placed = joints + np.array([x, 0.0, -lowest])
        return np.stack([placed[:, [j for j, _ in bones]], placed[:, [p for _, p in bones]]], axis=2)

    sample_segments = np.concatenate([segments(s, (i + 1) * spacing) for i, s in enumerate(samples)], axis=1)
    layers = [Segments("ground truth", segments(truth, 0.0), (30, 30, 30), thickness=0.025),
              Segments(f"samples ({len(futures)} of K={k})", sample_segments,
                       np.repeat(_palette(len(futures)), len(bones), axis=0), thickness=0.02)]
    row = (len(futures) + 1) * spacing  # ground truth and samples side by side along x
    return Scene(f"{dataset} {model}: {data.test_names[window]} ({spec.t_his} observed frames, then the futures)",
                 layers, spec.fps, look_at=np.array([row / 2 - spacing / 2, 0.0, 0.9]),
                 camera_offset=np.array([-0.15, -0.6, 0.2]) * row)


def design_scene(run: str, method: str = "transform2act", seed: int = 0, hold_s: float = 1.0) -> Scene:
    """A design (env name for the shipped one, or a run folder): the env's initial body, then the final
    design, each held ``hold_s`` s, then the final design driven by its controller for one episode."""
    from anima.design.envs import DesignEnv
    from anima.design.runs import load_run
    from anima.view.mujoco_layers import body_layers, geoms_of_bodies

    loaded = load_run(run, method)
    env = DesignEnv(loaded.cfg.env, fixed_design=loaded.design.to_dict(), max_exec_steps=loaded.cfg.max_exec_steps,
                    reset_noise=0.0)
    obs, _ = env.reset(seed=seed)
    fps = 1.0 / env.spec.control_dt
    qpos = [env.sim.data.qpos.copy()]
    while True:  # the loop of anima.design.viz.render_design_episode, keeping states instead of pixels
        actions, _ = loaded.policy.act([obs], deterministic=True)
        obs, _, term, trunc, _ = env.step(actions[0])
        qpos.append(env.sim.data.qpos.copy())
        if term or trunc:
            break
    initial = DesignEnv(loaded.cfg.env, skeleton_steps=0, attribute_steps=0, reset_noise=0.0)
    initial.reset(seed=seed)
    start_pose = initial.sim.data.qpos.copy()
    hold = round(hold_s * fps)
    first = body_layers(initial.sim.model, hold, _hold(start_pose),
                        {"initial design": (geoms_of_bodies(initial.sim.model, lambda _: True), 1.0)})[0]
    states = [qpos[0]] * hold + qpos  # the final design appears still, then moves
    final = body_layers(env.sim.model, len(states), _play(states),
                        {"final design": (geoms_of_bodies(env.sim.model, lambda _: True), 1.0)},
                        desc="episode frames")[0]
    final.start = hold
    return Scene(f"{run} ({loaded.cfg.env}, {method}): initial body, final design, then it moves", [first, final],
                 fps, look_at=np.array([0.0, 0.0, 0.5]), camera_offset=np.array([0.0, -4.0, 1.0]))


def _hold(qpos: np.ndarray):
    def set_state(data, _t: int) -> None:
        data.qpos[:] = qpos
    return set_state


def _play(states: list[np.ndarray]):
    def set_state(data, t: int) -> None:
        data.qpos[:] = states[t]
    return set_state
