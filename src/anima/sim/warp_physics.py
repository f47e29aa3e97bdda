"""The :mod:`anima.sim.physics` interface on MuJoCo Warp (``mujoco-warp``): N worlds of one model stepped by
GPU kernels (Warp also runs them on the CPU, slowly, which is what the tests use).

Import this module only when ``physics: warp`` is asked for: it imports ``warp`` and ``mujoco_warp``, the
optional extra ``pip install "anima[warp]"``.

Arrays. ``arrays="numpy"`` (what the numpy imitation env reads): the state and derived fields are numpy
arrays. On the CPU they are views of Warp's own buffers (no copies at all); on a GPU they are host mirrors,
the inputs uploaded before and everything downloaded after each :meth:`WarpPhysics.step`, one bulk copy
per field per policy step. ``arrays="torch"``: the same fields as torch tensors on Warp's device, sharing
its memory (``warp.to_torch``), so a torch pipeline keeps observations, rewards and the PPO batch on the
device with no host copies; :meth:`WarpPhysics.step` then returns a torch mask.

Precision: MuJoCo Warp computes in float32 (MuJoCo C in float64) and raises the solver tolerance to at
least 1e-6 for that reason, so trajectories agree with :class:`~anima.sim.physics.BatchPhysics` to float32
rounding amplified by contact events, not bit for bit (``tests/sim/test_warp_physics.py`` states the bound).

Blow-ups: MuJoCo Warp neither checks nor resets bad states as MuJoCo C does; :meth:`WarpPhysics.step`
reports the worlds whose state is non-finite or runaway, and the worlds whose contacts or constraint rows
overflowed their preallocated buffers (their physics was truncated, so it is not to be trusted either).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

try:
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # before mujoco_warp initializes Warp: no banner, no line per module
    import mujoco_warp as mjw
except ImportError as exc:
    raise ImportError("physics=warp needs MuJoCo Warp: pip install 'anima[warp]' (mujoco-warp, warp-lang)") from exc

from anima.sim.physics import DERIVED_FIELDS, MAX_SPEED, STATE_FIELDS, runaway

ARRAY_KINDS = ("numpy", "torch")
# Overflows that drop contacts or constraint rows. Hitting the solver's iteration limit is not among them:
# MuJoCo C stops at the same limit.
TRUNCATING_OVERFLOWS = int(mjw.OverflowType.NEFC | mjw.OverflowType.NJMAX_NNZ | mjw.OverflowType.BROADPHASE
                           | mjw.OverflowType.NARROWPHASE | mjw.OverflowType.CCD)
CONTACTS_PER_PAIR = 2  # capsule-plane and capsule-capsule make at most 2 contacts (sphere-plane 1)


def default_device() -> str:
    """The first GPU when Warp sees one, else the CPU."""
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def colliding_pairs(model: mujoco.MjModel) -> int:
    """Geom pairs of different bodies that the contype/conaffinity filter lets collide, plus explicit pairs."""
    contype, conaffinity, body = model.geom_contype, model.geom_conaffinity, model.geom_bodyid
    collide = ((contype[:, None] & conaffinity[None, :]) | (contype[None, :] & conaffinity[:, None])) != 0
    collide &= body[:, None] != body[None, :]
    return int(np.triu(collide, 1).sum()) + model.npair


def contact_capacity(model: mujoco.MjModel) -> tuple[int, int]:
    """(contacts, constraint rows) to preallocate per world: every colliding pair touching at once with
    ``CONTACTS_PER_PAIR`` contacts (right for the humanoid's capsules and spheres on a plane), each contact
    with its pyramidal or elliptic rows, plus one row per dof for limits and friction loss. A world that
    needs more is reported by :meth:`WarpPhysics.step`, not silently truncated."""
    contacts = max(CONTACTS_PER_PAIR * colliding_pairs(model), 1)
    condim = int(model.geom_condim.max(initial=1))
    pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    rows_per_contact = max(2 * (condim - 1), 1) if pyramidal else condim
    return contacts, contacts * rows_per_contact + 2 * model.nv + 6 * model.neq


class WarpPhysics:
    """N worlds of ``model`` in MuJoCo Warp on ``device`` (default: the GPU if any, else the CPU), with the
    attributes and methods of :class:`~anima.sim.physics.BatchPhysics`. ``velocities``: also make ``cvel``
    current after every step and reset. ``arrays``: ``numpy`` or ``torch`` (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, num_worlds: int, velocities: bool = False,
                 device: str | None = None, arrays: str = "numpy"):
        if arrays not in ARRAY_KINDS:
            raise ValueError(f"WarpPhysics: arrays must be one of {ARRAY_KINDS}, not {arrays!r}")
        self.model = model
        self.num_worlds = num_worlds
        self.velocities = velocities
        self.arrays = arrays
        self.device = wp.get_device(device or default_device())
        self._mirrored = arrays == "numpy" and self.device.is_cuda  # host copies, else shared memory
        self._graphs: dict[int, Any] = {}  # CUDA graph of one policy step, per substep count
        contacts, rows = contact_capacity(model)
        with wp.ScopedDevice(self.device):
            self.warp_model = mjw.put_model(model)
            self.warp_model.opt.warn_overflow = 0  # no kernel printf per overflow: step() reports the worlds
            self.warp_data = mjw.make_data(model, nworld=num_worlds, nconmax=contacts, njmax=rows)  # at qpos0
        self._fields = {name: getattr(self.warp_data, name) for name in STATE_FIELDS + DERIVED_FIELDS}
        for name, array in self._fields.items():
            setattr(self, name, self._expose(array))
        self.refresh()

    def _expose(self, array: wp.array) -> Any:
        if self.arrays == "torch":
            return wp.to_torch(array)
        if self._mirrored:
            return wp.empty(array.shape, dtype=array.dtype, device="cpu", pinned=True).numpy()
        return array.numpy()  # a view of the CPU buffer

    # -- host mirrors (numpy arrays of a GPU backend) -----------------------------------------------------
    def _upload_state(self) -> None:
        if self._mirrored:
            for name in STATE_FIELDS:
                self._fields[name].assign(getattr(self, name))

    def _download(self) -> None:
        if self._mirrored:
            for name, array in self._fields.items():
                wp.copy(wp.array(getattr(self, name), dtype=array.dtype, device="cpu", copy=False), array)
            wp.synchronize_device(self.device)

    # -- stepping ----------------------------------------------------------------------------------------
    def _derive(self) -> None:
        """The derived arrays at the current state: positions, position sensors (the contact sensors), and
        with ``velocities`` the velocity stage, as ``mujoco.batch`` computes them for its stage."""
        m, d = self.warp_model, self.warp_data
        mjw.fwd_position(m, d)
        d.sensordata.zero_()
        mjw.sensor_pos(m, d)
        if self.velocities:
            mjw.fwd_velocity(m, d)
            mjw.sensor_vel(m, d)

    def _advance(self, nstep: int) -> None:
        self.warp_data.overflow.zero_()
        for _ in range(nstep):
            mjw.step(self.warp_model, self.warp_data)
        self._derive()

    def step(self, nstep: int) -> Any:
        """Advance every world ``nstep`` substeps with the current inputs; derived arrays then describe
        the new state. Returns the worlds that blew up [N] (numpy, or torch on the device)."""
        self._upload_state()
        with wp.ScopedDevice(self.device):
            if self.device.is_cuda:
                self._launch_graph(nstep)
            else:
                self._advance(nstep)
        self._download()
        return self._blown_up()

    def _launch_graph(self, nstep: int) -> None:
        """One CUDA graph per substep count: the hundreds of kernel launches of a policy step in one."""
        if nstep not in self._graphs:
            self._advance(nstep)  # loads every module before capture (no compilation inside a graph)
            with wp.ScopedCapture(device=self.device) as capture:
                self._advance(nstep)
            self._graphs[nstep] = capture.graph
            return  # the warm-up run was this step: a capture records kernels without running them
        wp.capture_launch(self._graphs[nstep])

    def _blown_up(self) -> Any:
        overflow = self.overflowed()
        if self.arrays == "numpy":
            return runaway(self.qpos, self.qvel) | overflow
        import torch

        qpos, qvel = self.qpos, self.qvel
        finite = torch.isfinite(qpos).all(1) & torch.isfinite(qvel).all(1)
        return ~finite | (qvel.abs().amax(1) > MAX_SPEED) | overflow

    def overflowed(self) -> Any:
        """Worlds [N] whose contacts or constraint rows overflowed their buffers during the last step."""
        flags = self.warp_data.overflow
        if self.arrays == "torch":
            return (wp.to_torch(flags) & TRUNCATING_OVERFLOWS) != 0
        return (flags.numpy() & TRUNCATING_OVERFLOWS) != 0

    # -- resets ------------------------------------------------------------------------------------------
    def set_state(self, ids: np.ndarray, qpos: Any, qvel: Any) -> None:
        """Put worlds ``ids`` at (qpos, qvel) with zero inputs and a fresh solver warmstart."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        mask = np.zeros(self.num_worlds, dtype=bool)
        mask[ids] = True
        self._upload_state()  # the other worlds' inputs, as the caller left them
        with wp.ScopedDevice(self.device):
            mjw.reset_data(self.warp_model, self.warp_data, reset=wp.array(mask, dtype=bool))
        if self._mirrored:
            for name in STATE_FIELDS:
                getattr(self, name)[:] = self._fields[name].numpy()
        if self.arrays == "torch":
            import torch

            rows = torch.as_tensor(ids, device=self.qpos.device)
            self.qpos[rows] = torch.as_tensor(qpos, dtype=self.qpos.dtype, device=self.qpos.device)
            self.qvel[rows] = torch.as_tensor(qvel, dtype=self.qvel.dtype, device=self.qvel.device)
        else:
            self.qpos[ids] = qpos
            self.qvel[ids] = qvel
        self.refresh(ids)

    def reset_where(self, mask: Any, qpos: Any, qvel: Any) -> None:
        """Put the worlds where ``mask`` (a torch bool tensor [N] on the device; ``arrays="torch"``) at
        their rows of ``qpos`` [N, nq] and ``qvel`` [N, nv], with zero inputs and a fresh warmstart, the
        other worlds untouched: the env's device-path resets, with no copy to the host."""
        import torch

        if self.arrays != "torch":
            raise ValueError("WarpPhysics.reset_where needs arrays='torch' (numpy arrays: set_state)")
        with wp.ScopedDevice(self.device):
            mjw.reset_data(self.warp_model, self.warp_data, reset=wp.from_torch(mask.contiguous(), dtype=wp.bool))
        keep = mask[:, None]
        self.qpos.copy_(torch.where(keep, qpos.to(self.qpos.dtype), self.qpos))
        self.qvel.copy_(torch.where(keep, qvel.to(self.qvel.dtype), self.qvel))
        self.refresh()

    def refresh(self, ids: np.ndarray | None = None) -> None:
        """Recompute derived arrays after a direct write to the state. All worlds are recomputed (Warp's
        kernels run over all of them); the derived stage depends on the state alone, so the others keep
        their values."""
        self._upload_state()
        with wp.ScopedDevice(self.device):
            self._derive()
        self._download()

    def data(self, world: int) -> mujoco.MjData:
        """A materialized copy of one world (to render it or hand it to any MuJoCo function)."""
        self._upload_state()
        result = mujoco.MjData(self.model)
        mjw.get_data_into(result, self.model, self.warp_data, world_id=world)
        return result
