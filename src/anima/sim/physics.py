"""The physics of N worlds of one model behind one call per policy step.

Envs see only this interface: state and input arrays ``[N, ...]`` (``qpos``, ``qvel``, ``ctrl``,
``qfrc_applied``, ``xfrc_applied``) that they read and write in place, derived arrays refreshed at the
new state by :meth:`step` (``xpos``, ``xquat``, ``xipos``, ``sensordata``, ``subtree_com``; with
``velocities=True`` also ``cvel``, from which :func:`body_velocities` gives body velocities), :meth:`step`
itself, and :meth:`set_state` for resets (derived arrays of the worlds it set are current when next read).
Nothing else of MuJoCo leaks into observations, rewards or PPO, so a GPU backend (MuJoCo Warp) can
implement the same attributes on device arrays.

:class:`BatchPhysics` is the CPU backend: ``mujoco.batch.Batch`` keeps every world's integration state
(qpos, qvel, warmstart, inputs) in rows and steps all of them in C with one Python call, bit-identical to a
loop over one ``MjData`` per world. It is not persistent: one ``MjData`` serves every world and stays in
cache, which was faster than a persistent batch's continued steps (they skip recomputing the position and
velocity stages, but run one ``MjData`` per world out of cache; docs/results/sim_v2/env_speed.md).
:class:`LoopPhysics` is the same interface over one ``MjData`` per
world with a Python hook before every substep, for controllers that must run per substep (stable PD).

Blow-ups: MuJoCo resets a world whose positions, velocities or accelerations become bad and raises a
warning; :meth:`step` returns a mask of the worlds where that happened (or where the state is non-finite
or runaway), so the env ends those episodes instead of training on a teleported body.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from anima.sim import frames

WARNING_COUNT = 1  # mjWarningStat columns: (lastinfo, number)
BAD_STATE_WARNINGS = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                       mujoco.mjtWarning.mjWARN_BADQACC)]
BAD_STATE_COLUMNS = slice(min(BAD_STATE_WARNINGS), max(BAD_STATE_WARNINGS) + 1)  # consecutive in mjtWarning
MAX_SPEED = 1e3  # rad/s or m/s: no motion of a human body reaches it; a state beyond it is a blow-up
STATE_FIELDS = ("qpos", "qvel", "ctrl", "qfrc_applied", "xfrc_applied")
DERIVED_FIELDS = ("xpos", "xquat", "xipos", "sensordata", "subtree_com", "cvel")


def runaway(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Worlds [N] whose state is non-finite or faster than any body moves (|v| <= MAX_SPEED is false for
    a non-finite velocity too, so one comparison checks both)."""
    with np.errstate(invalid="ignore"):
        return ~(np.logical_and.reduce(np.isfinite(qpos), axis=1)
                 & np.logical_and.reduce(np.abs(qvel) <= MAX_SPEED, axis=1))


def body_velocities(physics, body_ids: np.ndarray | slice, root_id: int,
                    rows: np.ndarray | slice = slice(None)) -> np.ndarray:
    """World linear velocities [N, B, 3] of the origins of ``body_ids`` (ids or a slice of them; one
    kinematic tree whose root body is ``root_id``) in worlds ``rows``, from ``cvel``, the spatial velocity
    (angular, linear) about the tree's center of mass: v(p) = v_com + w x (p - com). Needs a backend built
    with ``velocities=True``."""
    cvel = physics.cvel[rows][:, body_ids]
    lever = physics.xpos[rows][:, body_ids] - physics.subtree_com[rows][:, root_id][:, None]
    return cvel[..., 3:] + frames.cross(cvel[..., :3], lever)


class Derived:
    """A derived array of :class:`BatchPhysics`, current when read: worlds whose state was set since the
    last step are computed first, all in one forward call. A reset thus costs no forward when nothing
    reads a derived array before the next step (which computes them for every world): the imitation
    observation reads only qpos and qvel."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, physics: BatchPhysics | None, owner: type | None = None) -> np.ndarray:
        if physics is None:
            return self
        physics.refresh_stale()
        return physics.derived[self.name]


class BatchPhysics:
    """N worlds of ``model`` stepped by ``mujoco.batch`` on ``nthread`` threads (1 per rollout worker).
    ``velocities``: also make the velocity stage (``cvel``) current after every step and reset."""

    xpos = Derived()
    xquat = Derived()
    xipos = Derived()
    sensordata = Derived()
    subtree_com = Derived()
    cvel = Derived()

    def __init__(self, model: mujoco.MjModel, num_worlds: int, nthread: int = 1, velocities: bool = False):
        self.model = model
        self.num_worlds = num_worlds
        self.stage = mujoco.mjtStage.mjSTAGE_VEL if velocities else mujoco.mjtStage.mjSTAGE_POS
        self.batch = mjbatch.Batch(model, num_worlds, nthread=nthread)
        for name in STATE_FIELDS:
            setattr(self, name, self.batch.bind(name))
        self.derived = {name: self.batch.bind(name) for name in DERIVED_FIELDS}
        self.stale: set[int] = set()  # worlds set since their derived arrays were last computed
        self.batch.reset(stage=self.stage)
        self._fresh_row = self.batch.state[0].copy()  # a world's state after a reset: zero inputs, no warmstart

    def step(self, nstep: int) -> np.ndarray:
        """Advance every world ``nstep`` substeps with the current inputs; derived arrays then describe
        the new state. Returns the worlds that blew up [N] (their state is not to be trusted)."""
        before = np.add.reduce(self.batch.warning[:, BAD_STATE_COLUMNS, WARNING_COUNT], axis=1)
        failed = np.zeros(self.num_worlds, bool)
        self.stale.clear()  # the step computes every world's derived arrays at its new state
        try:
            self.batch.step(nstep=nstep, stage=self.stage)
        except mjbatch.SimulationError as exc:  # a MuJoCo error in some worlds: the others ran to completion
            failed[exc.ids] = True
        reset = np.add.reduce(self.batch.warning[:, BAD_STATE_COLUMNS, WARNING_COUNT], axis=1) > before
        return failed | reset | runaway(self.qpos, self.qvel)

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put worlds ``ids`` at (qpos, qvel) with zero inputs and a fresh solver warmstart; their derived
        arrays are computed when next read (:class:`Derived`)."""
        ids = np.asarray(ids, dtype=np.int64)
        self.batch.state[ids] = self._fresh_row  # what batch.reset writes, without resetting the whole MjData
        self.batch.warning[ids] = 0  # as a reset clears them: MuJoCo's own resets (bad states) set them to 1
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.stale.update(ids.tolist())

    def refresh(self, ids: np.ndarray) -> None:
        """Recompute derived arrays after a direct write to the state of worlds ``ids`` (sorted, unique)."""
        ids = np.asarray(ids, dtype=np.int64)
        self.stale.difference_update(ids.tolist())
        self.batch.forward(ids, stage=self.stage)

    def refresh_stale(self) -> None:
        """Compute the derived arrays of the worlds set since the last step (one forward for all of them)."""
        if self.stale:
            self.refresh(sorted(self.stale))

    def data(self, world: int) -> mujoco.MjData:
        """A materialized copy of one world (to render it or hand it to any MuJoCo function)."""
        self.refresh_stale()
        return self.batch.get_data(world)


class LoopPhysics:
    """The :class:`BatchPhysics` interface over one ``MjData`` per world, calling ``before_substep(world,
    data)`` before every substep (per-substep control in Python; slower, used for stable PD)."""

    def __init__(self, model: mujoco.MjModel, num_worlds: int,
                 before_substep: Callable[[int, mujoco.MjData], None], velocities: bool = False):
        self.model = model
        self.num_worlds = num_worlds
        self.velocities = velocities
        self.datas = [mujoco.MjData(model) for _ in range(num_worlds)]
        self.before_substep = before_substep
        for name in STATE_FIELDS + DERIVED_FIELDS:
            shape = getattr(self.datas[0], name).shape
            setattr(self, name, np.zeros((num_worlds, *shape)))
        for i in range(num_worlds):
            mujoco.mj_forward(model, self.datas[i])
            self._read(i)

    def _read(self, i: int) -> None:
        d = self.datas[i]
        for name in STATE_FIELDS + DERIVED_FIELDS:
            getattr(self, name)[i] = getattr(d, name)

    def step(self, nstep: int) -> np.ndarray:
        blew_up = np.zeros(self.num_worlds, bool)
        for i, d in enumerate(self.datas):
            before = sum(d.warning[w].number for w in BAD_STATE_WARNINGS)
            for name in ("ctrl", "qfrc_applied", "xfrc_applied"):
                getattr(d, name)[:] = getattr(self, name)[i]
            for _ in range(nstep):
                self.before_substep(i, d)
                mujoco.mj_step(self.model, d)
            mujoco.mj_fwdPosition(self.model, d)  # derived arrays at the new state, as BatchPhysics gives
            mujoco.mj_sensorPos(self.model, d)
            if self.velocities:
                mujoco.mj_fwdVelocity(self.model, d)
            blew_up[i] = sum(d.warning[w].number for w in BAD_STATE_WARNINGS) > before
            self._read(i)
        return blew_up | runaway(self.qpos, self.qvel)

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        for k, i in enumerate(np.atleast_1d(ids)):
            d = self.datas[i]
            mujoco.mj_resetData(self.model, d)
            d.qpos[:] = np.reshape(qpos, (-1, self.model.nq))[k]
            d.qvel[:] = np.reshape(qvel, (-1, self.model.nv))[k]
            mujoco.mj_forward(self.model, d)
            self._read(i)

    def refresh(self, ids: np.ndarray) -> None:
        for i in np.atleast_1d(ids):
            d = self.datas[i]
            d.qpos[:], d.qvel[:] = self.qpos[i], self.qvel[i]
            mujoco.mj_forward(self.model, d)
            self._read(i)

    def data(self, world: int) -> mujoco.MjData:
        return self.datas[world]
