"""Design env speed on this CPU: env steps/s and designs built/s, side by side.

    python3 benchmarks/design_speed.py [--seconds 3]

Per env (one process, one thread):
- ``designs/s``: random designs (5 random edits from D_0, random attributes) built with MjSpec and compiled;
  ``designs/s @20``: full-size 20-node designs (the ANCHORS.md reference: ~220 models/s for a 20-body,
  57-hinge tree, MjSpec build + compile, on this machine class);
- ``exec steps/s``: execution-stage env steps (8 physics substeps + observation) with random controls;
- ``episode steps/s``: whole Transform2Act episodes (random edits, rebuild, execution) with random actions;
- ``policy steps/s``: the same episodes with the GNN policy choosing actions for 16 envs at once.

``--jsmlp``: forward + backward node rows/s of one joint-specialised MLP (64 -> 128 -> 128 -> 2, every layer
per joint code) over the nodes of 512 random locomotion-2d designs, three ways side by side: grouped
``bmm`` (``anima.rl.gnn.JointGroups``, what the policy uses), per-node weight gathering (``einsum`` over
``W[code_i]``), and one shared MLP of the same sizes (the cost of no specialisation), with ratios.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import torch

from anima.design.build import build_model
from anima.design.envs import EXECUTION, DesignEnv, env_names, get_spec
from anima.design.graph import ADD_JOINT, random_design
from anima.design.policy import policy_for


def _rate(fn, seconds: float) -> float:
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        n += fn()
    return n / (time.perf_counter() - t0)


def designs_per_s(name: str, seconds: float, full: bool = False) -> float:
    spec, rng = get_spec(name), np.random.default_rng(0)
    pool = []
    for _ in range(200):
        d = random_design(spec.space, rng, 5, start=spec.initial(spec.space))
        if full:
            while d.num_nodes < spec.space.max_nodes:
                d = d.apply_skeleton(np.full(d.num_nodes, ADD_JOINT))
        pool.append(d)
    it = iter(range(10**9))

    def one() -> int:
        build_model(pool[next(it) % len(pool)], spec.world)
        return 1

    return _rate(one, seconds)


def _random_action(env: DesignEnv, obs: dict, rng: np.random.Generator) -> np.ndarray:
    if obs["stage"] == 0:
        return np.array([rng.choice(np.flatnonzero(m)) for m in obs["mask"]])
    if obs["stage"] == 1:
        return rng.normal(0, 0.3, (len(obs["parent"]), env.spec.space.attr_dim))
    return rng.uniform(-1, 1, env.num_controls)


def env_steps_per_s(name: str, seconds: float, exec_only: bool) -> float:
    rng = np.random.default_rng(0)
    env = DesignEnv(name)
    obs, _ = env.reset(seed=0)
    if exec_only:
        while obs["stage"] != EXECUTION:
            obs, *_ = env.step(_random_action(env, obs, rng))
        env = DesignEnv(name, fixed_design=env.design.to_dict())
        obs, _ = env.reset(seed=0)
    state = {"obs": obs}

    def one() -> int:
        obs, _, term, trunc, _ = env.step(_random_action(env, state["obs"], rng))
        state["obs"] = env.reset()[0] if term or trunc else obs
        return 1

    return _rate(one, seconds)


def policy_steps_per_s(name: str, seconds: float, num_envs: int = 16) -> float:
    envs = [DesignEnv(name) for _ in range(num_envs)]
    policy = policy_for(envs[0].spec)
    obs = [e.reset(seed=i)[0] for i, e in enumerate(envs)]
    g = torch.Generator().manual_seed(0)
    state = {"obs": obs}

    def one() -> int:
        actions, _ = policy.act(state["obs"], generator=g)
        nxt = []
        for e, a in zip(envs, actions, strict=True):
            o, _, term, trunc, _ = e.step(a)
            nxt.append(e.reset()[0] if term or trunc else o)
        state["obs"] = nxt
        return num_envs

    return _rate(one, seconds)


def _jsmlp_rates(seconds: float) -> dict[str, float]:
    from anima.design.policy import JSMLP
    from anima.rl.gnn import JointGroups

    spec, rng = get_spec("locomotion-2d"), np.random.default_rng(0)
    codes = np.concatenate([random_design(spec.space, rng, 5, start=spec.initial(spec.space)).codes()
                            for _ in range(512)])
    code = torch.from_numpy(codes)
    h = torch.randn(len(code), 64)
    head = JSMLP(64, 2, (128, 128), spec.space.num_codes)
    shared = torch.nn.Sequential(torch.nn.Linear(64, 128), torch.nn.Tanh(), torch.nn.Linear(128, 128),
                                 torch.nn.Tanh(), torch.nn.Linear(128, 2))

    def gathered(x: torch.Tensor) -> torch.Tensor:
        for k, layer in enumerate(head.layers):
            x = torch.einsum("noi,ni->no", layer.weight.index_select(0, code), x) + layer.bias.index_select(0, code)
            x = torch.tanh(x) if k < len(head.layers) - 1 else x
        return x

    forwards = {"grouped bmm": lambda: head(h, JointGroups(code)), "per-node gather": lambda: gathered(h),
                "shared MLP": lambda: shared(h)}

    def rate(forward) -> float:
        def one() -> int:
            forward().sum().backward()
            return len(code)

        return _rate(one, seconds)

    return {name: rate(fn) for name, fn in forwards.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per measurement")
    parser.add_argument("--jsmlp", action="store_true", help="only the joint-specialised MLP comparison")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, 1 thread; "
          f"load average {os.getloadavg()[0]:.1f}")
    if args.jsmlp:
        rates = _jsmlp_rates(args.seconds)
        base = rates["grouped bmm"]
        for name, r in rates.items():
            print(f"{name:<16} {r:>10.0f} node rows/s (fwd+bwd)  {r / base:>5.2f}x grouped bmm")
        return
    header = (f"{'env':<14} {'designs/s':>10} {'designs/s @20':>14} {'vs anchor 220':>14} {'exec steps/s':>13} "
              f"{'episode steps/s':>16} {'policy steps/s':>15}")
    print(header)
    for name in env_names():
        d = designs_per_s(name, args.seconds)
        d20 = designs_per_s(name, args.seconds, full=True)
        ex = env_steps_per_s(name, args.seconds, exec_only=True)
        ep = env_steps_per_s(name, args.seconds, exec_only=False)
        po = policy_steps_per_s(name, args.seconds)
        print(f"{name:<14} {d:>10.0f} {d20:>14.0f} {d20 / 220:>13.2f}x {ex:>13.0f} {ep:>16.0f} {po:>15.0f}",
              flush=True)


if __name__ == "__main__":
    main()
