"""Evaluate the comparison runs, plot their learning curves and designs, optionally ship seed-0 models.

    python3 experiments/design_report.py [--runs runs/design] [--tag NAME] [--episodes 5] [--ship]

Reads ``RUNS/<method>-<env>-s<seed>`` (written by ``experiments/design_compare.py``). Writes
``docs/figures/design_<tag>_<env>.png`` (forward distance with mean controls, and reward, from each run's
periodic evaluation, mean +- std over the finished seeds; random search = best member so far), ``docs/figures/
design_<tag>_designs_<envs>.png`` (the seed-0 final designs), ``experiments/design_<tag>_results.json`` (one record
per finished run: final design evaluated over ``--episodes`` episodes with mean controls and again with
sampled controls, as ``anima design evaluate RUN [--sampled] --json``; a run with a record is not evaluated
again unless ``--reevaluate``) and prints the markdown table of
docs/results/design.md (mean +- std over seeds, and Transform2Act / random search forward distance).
``--ship`` copies every method's seed-0 run to ``assets/pretrained/design/<method>/<env>.pt`` (seed 0 by
rule, never the best seed).

A fresh checkout has no ``runs/``, so the comparison spans sessions through ``--archive`` (committed):
each finished run is evaluated once, its record kept in the results file (keyed by env, method and seed),
and its ``summary.json`` and ``eval.csv`` files (random search: every member's) copied to
``ARCHIVE/<run>/``; the curves are drawn from the runs folder, else from the archive, and
``experiments/design_compare.py`` skips archived runs.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

import anima  # noqa: F401  (chooses the headless GL backend before mujoco)
from anima.design.runs import load_run, ship, shipped_path
from anima.design.train import evaluate_design
from anima.design.viz import design_picture, plot_curves
from anima.render import write_png

ENVS = ("locomotion-2d", "gap-crosser", "locomotion-3d", "swimmer")
METHODS = {"transform2act": "Transform2Act", "random-search": "random graph search", "no-gnn": "T2A w/o GNN"}
ARCHIVE = Path(__file__).with_name("design_compare_runs")


def _has_curve(run: Path) -> bool:
    """A finished run with evaluations: the curves are of the runs the table scores (an unfinished run's
    shorter curve would cut every curve of its env at its last evaluation)."""
    done = (run / "summary.json").is_file()
    return done and ((run / "eval.csv").is_file() or any(run.glob("member*/eval.csv")))


def _runs(root: Path, method: str, env: str, archive: Path = ARCHIVE) -> list[Path]:
    """Finished runs with evaluations (random search: in its member directories), each from the runs
    folder, else from the archive of earlier sessions."""
    local = {p.name: p for p in root.glob(f"{method}-{env}-s*") if _has_curve(p)}
    kept = {p.name: p for p in archive.glob(f"{method}-{env}-s*") if _has_curve(p)}
    return [local.get(name, kept.get(name)) for name in sorted(kept | local)]


def _archive(run: Path, archive: Path) -> None:
    """Copy what the report needs of a finished run (its summary and evaluation curves) to ``archive``."""
    out = archive / run.name
    for path in [run / "summary.json", *run.glob("eval.csv"), *run.glob("member*/eval.csv")]:
        target = out / path.relative_to(run)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)


def _key(record: dict) -> tuple[str, str, int]:
    return record["env"], record["method"], int(record["seed"])


def _evaluate(run: Path, episodes: int) -> dict:
    loaded = load_run(run)
    mean = evaluate_design(loaded.policy, loaded.cfg, loaded.design, episodes)
    sampled = evaluate_design(loaded.policy, loaded.cfg, loaded.design, episodes, sampled=True)
    return {"run": str(run), "env": loaded.cfg.env, "method": loaded.cfg.method, "seed": loaded.cfg.seed,
            "reward": mean["reward"], "distance_m": mean["distance_m"], "episode_length": mean["episode_length"],
            "reward_sampled": sampled["reward"], "distance_sampled_m": sampled["distance_m"],
            "episode_length_sampled": sampled["episode_length"], "num_joints": loaded.design.num_joints,
            "env_steps": loaded.info.get("env_steps"), "train_minutes": loaded.info.get("train_minutes"),
            "design": loaded.design.summary()}


def _pm(values: list[float], digits: int = 2) -> str:
    return f"{np.mean(values):.{digits}f} ± {np.std(values):.{digits}f}" if values else "-"


def _table(records: list[dict]) -> str:
    lines = ["| env | method | seeds | env steps | distance (m), mean ctrl | distance (m), sampled | "
             "reward, mean ctrl | reward, sampled | joints | T2A / RGS distance (common seeds) |", "|" + "---|" * 10]
    for env in ENVS:
        by = {m: [r for r in records if r["env"] == env and r["method"] == m] for m in METHODS}
        for method, label in METHODS.items():
            rs = by[method]
            if not rs:
                continue
            ratio = "-"
            common = {r["seed"] for r in rs} & {r["seed"] for r in by["random-search"]}
            if method == "transform2act" and common:  # over the seeds both have (a partial run set differs)
                t2a = np.mean([r["distance_m"] for r in rs if r["seed"] in common])
                rgs = np.mean([r["distance_m"] for r in by["random-search"] if r["seed"] in common])
                ratio = f"{t2a / rgs:.2f}x" if rgs > 0 else f"{t2a:.2f} m vs {rgs:.2f} m"
                ratio += f" ({len(common)} seed{'s' if len(common) > 1 else ''})"
            lines.append(
                f"| {env} | {label} | {len(rs)} | {int(np.mean([r['env_steps'] for r in rs])):,} | "
                f"{_pm([r['distance_m'] for r in rs])} | {_pm([r['distance_sampled_m'] for r in rs])} | "
                f"{_pm([r['reward'] for r in rs], 1)} | {_pm([r['reward_sampled'] for r in rs], 1)} | "
                f"{np.mean([r['num_joints'] for r in rs]):.1f} | {ratio} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=Path, default=Path("runs/design"))
    parser.add_argument("--tag", default="compare", help="names the figures and the results file")
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--ship", action="store_true")
    parser.add_argument("--archive", type=Path, default=ARCHIVE, help="finished runs of earlier sessions")
    parser.add_argument("--reevaluate", action="store_true", help="evaluate runs that already have a record")
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=ENVS)
    args = parser.parse_args()
    args.figures.mkdir(parents=True, exist_ok=True)
    results = Path(f"experiments/design_{args.tag}_results.json")
    kept = {_key(r): r for r in json.loads(results.read_text())} if results.is_file() else {}
    pictures = []
    for env in args.envs:
        groups = {label: _runs(args.runs, m, env, args.archive) for m, label in METHODS.items()}
        groups = {k: v for k, v in groups.items() if v}
        if not groups:
            continue
        plot_curves(groups, args.figures / f"design_{args.tag}_{env}.png", title=f"{env}: forward distance")
        plot_curves(groups, args.figures / f"design_{args.tag}_{env}_reward.png", title=f"{env}: reward",
                    metric="reward_mean", ylabel="episode reward, mean control")
        for method in METHODS:
            for run in sorted(args.runs.glob(f"{method}-{env}-s*")):
                if not (run / "summary.json").is_file():
                    continue  # unfinished: curve only
                seed = int(run.name.rsplit("-s", 1)[1])
                if (env, method, seed) not in kept or args.reevaluate:  # each finished run evaluated once
                    rec = _evaluate(run, args.episodes)
                    kept[_key(rec)] = rec
                    print(json.dumps({k: v for k, v in rec.items() if k != "design"}), flush=True)
                _archive(run, args.archive)
                if seed == 0:
                    pictures.append(design_picture(env, load_run(run).design, 320, 240))
                    if args.ship:
                        path = ship(run, shipped_path(env, method), method)
                        print(f"shipped {path} ({path.stat().st_size / 1e6:.2f} MB)")
    if pictures:
        blank = np.zeros_like(pictures[0])
        rows = [np.concatenate(pictures[i:i + 3] + [blank] * (3 - len(pictures[i:i + 3])), 1)
                for i in range(0, len(pictures), 3)]
        write_png(args.figures / f"design_{args.tag}_designs_{'_'.join(args.envs)}.png", np.concatenate(rows, 0))
    records = sorted(kept.values(), key=lambda r: (ENVS.index(r["env"]), r["method"], r["seed"]))
    results.write_text(json.dumps(records, indent=1) + "\n")
    print(_table(records))


if __name__ == "__main__":
    main()
