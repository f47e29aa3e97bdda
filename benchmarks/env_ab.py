"""A/B of the imitation env's speed: the code of a git revision against the working tree's, in one process,
interleaved policy step by policy step, each against the raw ``mj_step`` bound on the states it visited.

Usage: ``python benchmarks/env_ab.py [--base HEAD] [--steps 400] [--rfc implicit] [--clock cpu|wall]``.

On a shared machine the load changes from second to second, so two runs of ``env_throughput.py`` a minute
apart differ by more than a speed change of a few percent. Here the base revision's ``src/anima`` is
extracted (``git archive``) as a package ``anima_base`` (its imports renamed), both envs get the same
random actions, and every policy step runs base env, raw bound, new env, raw bound (the order alternating
between steps): load hits both alike. The raw bound is ``env_throughput.py``'s (``--envs`` MjData stepped
round-robin, only ``mj_step`` timed), on each env's own states; resets are the rollout runner's
(``env_throughput.reset_finished``). Printed per side: ``ratio`` = sum of raw times / sum of env times
over all steps (as ``env_throughput.py``'s ``ratio``), its spread over ten blocks of steps, and the
difference new - base with its standard error over the blocks.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

import mujoco
import numpy as np
from env_throughput import CLOCKS, reset_finished

REPO = Path(__file__).resolve().parents[1]
BLOCKS = 10


def extract_base(rev: str, into: Path) -> None:
    """``src/anima`` of ``rev`` (but its pretrained policies) as the package ``anima_base`` under ``into``,
    its imports renamed."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "src/anima",
                              ":(exclude)src/anima/assets/pretrained"], check=True,
                             capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    package = into / "anima_base"
    (into / "src" / "anima").rename(package)
    for path in package.rglob("*.py"):
        text = path.read_text()
        path.write_text(re.sub(r"\b(from|import) anima(\.|\b)", r"\1 anima_base\2", text))


def step_once(env, actions: np.ndarray, clock) -> tuple[float, tuple[np.ndarray, ...]]:
    """Time of one batched step and its resets; the pre-step state and the inputs the step applied."""
    phys = env.physics
    qpos, qvel = phys.qpos.copy(), phys.qvel.copy()
    start = clock()
    _, _, terminated, truncated, _ = env.step_batch(actions)
    reset_finished(env, np.flatnonzero(terminated | truncated))
    elapsed = clock() - start
    return elapsed, (qpos, qvel, phys.ctrl.copy(), phys.qfrc_applied.copy())


def raw_step(model: mujoco.MjModel, datas: list, state: tuple[np.ndarray, ...], substeps: int, clock) -> float:
    elapsed = 0.0
    for i, d in enumerate(datas):
        d.qpos[:], d.qvel[:], d.ctrl[:], d.qfrc_applied[:] = (x[i] for x in state)
        start = clock()
        mujoco.mj_step(model, d, nstep=substeps)
        elapsed += clock() - start
    return elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="HEAD", help="git revision to compare the working tree with")
    ap.add_argument("--steps", type=int, default=400, help="timed policy steps (after 20 of warm-up)")
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--rfc", default="implicit")
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    args = ap.parse_args()
    clock = CLOCKS[args.clock]
    with tempfile.TemporaryDirectory() as tmp:
        extract_base(args.base, Path(tmp))
        sys.path.insert(0, tmp)
        sides = {name: importlib.import_module(f"{package}.sim.imitation")
                 for name, package in (("base", "anima_base"), ("new", "anima"))}
        envs = {name: module.ImitationVecEnv(module.ImitationConfig(rfc=args.rfc), args.envs)
                for name, module in sides.items()}
    model = envs["new"].model
    datas = {name: [mujoco.MjData(model) for _ in range(args.envs)] for name in envs}
    substeps = envs["new"].cfg.substeps
    rng = np.random.default_rng(0)
    times = {name: np.zeros((args.steps, 2)) for name in envs}  # (env, raw) per step
    for k in range(args.steps + 20):
        actions = (0.05 * rng.standard_normal((args.envs, *envs["new"].action_space.shape))).astype(np.float32)
        for name in (("base", "new") if k % 2 == 0 else ("new", "base")):
            env_time, state = step_once(envs[name], actions, clock)
            raw_time = raw_step(model, datas[name], state, substeps, clock)
            if k >= 20:
                times[name][k - 20] = env_time, raw_time
    blocks = {name: t[: len(t) // BLOCKS * BLOCKS].reshape(BLOCKS, -1, 2).sum(axis=1) for name, t in times.items()}
    block_ratio = {name: b[:, 1] / b[:, 0] for name, b in blocks.items()}
    print(f"{args.envs} worlds, rfc={args.rfc}, {args.steps} interleaved policy steps, {args.clock} clock, "
          f"base {args.base}")
    for name, t in times.items():
        r = block_ratio[name]
        print(f"{name}: ratio {t[:, 1].sum() / t[:, 0].sum():.4f} (blocks {r.min():.4f}-{r.max():.4f}); env "
              f"{t[:, 0].mean() * 1e3:.2f} ms per step, raw {t[:, 1].mean() * 1e3:.2f} ms")
    diff = block_ratio["new"] - block_ratio["base"]
    print(f"new - base: {diff.mean():+.4f} +- {diff.std(ddof=1) / np.sqrt(BLOCKS):.4f} (standard error over "
          f"{BLOCKS} blocks)")


if __name__ == "__main__":
    main()
