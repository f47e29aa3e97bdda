"""``anima forecast train | eval | sample``: the CLI group of the forecasting models.

Only parsing lives here; torch and the models are imported inside the command functions.
``python3 -m anima.forecast.commands ACTION ...`` runs the same group without the ``anima`` dispatcher.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def _default_run(dataset: str, model: str, seed: int) -> Path:
    return Path("runs") / f"forecast-{dataset}-{model}-s{seed}-{time.strftime('%Y%m%d-%H%M%S')}"


def _train(args: argparse.Namespace) -> int:
    from anima.config import config_from_args, config_from_dict
    from anima.forecast.config import TrainConfig
    from anima.forecast.train import train

    extra = {}
    if args.resume:
        if args.out is None:
            raise FileNotFoundError("--resume needs --out RUN (the run directory to continue)")
        saved = Path(args.out) / "config.json"
        if saved.is_file():  # continue with the run's own settings unless a flag overrides one
            extra = json.loads(saved.read_text())
    cfg = config_from_args(TrainConfig, args, extra=extra)
    cfg = config_from_dict(TrainConfig, {}, base=cfg)
    out = Path(args.out) if args.out else _default_run(cfg.dataset, cfg.model, cfg.seed)
    print(f"forecast train: {cfg.resolved()} -> {out}", flush=True)

    def progress(rec: dict) -> None:
        terms = " ".join(f"{k} {v:.4g}" for k, v in rec.items() if k not in ("epoch", "train_seconds"))
        print(f"epoch {rec['epoch']} [{rec['train_seconds']:.0f} s] {terms}", flush=True)

    result = train(cfg, out, resume=args.resume, progress=progress)
    print(f"done: {result.epochs_done} epochs, {result.train_seconds:.1f} s training -> {result.checkpoint}")
    return 0


def _load(args: argparse.Namespace):
    from anima.forecast.evaluate import shipped_checkpoint
    from anima.forecast.models import Forecaster

    where = args.run if args.run else shipped_checkpoint(args.dataset, args.model)
    fc = Forecaster.load(where)
    if fc.model != args.model or fc.payload["dataset"] != args.dataset:
        from anima.errors import ConfigError

        raise ConfigError(
            f"{where} is a {fc.payload['dataset']} {fc.model} checkpoint, not {args.dataset} {args.model}"
        )
    return fc, where


def _eval(args: argparse.Namespace) -> int:
    import torch

    from anima.forecast.data import load_dataset
    from anima.forecast.evaluate import evaluate

    torch.set_num_threads(args.threads)
    fc, where = _load(args)
    data = load_dataset(args.dataset)
    res = evaluate(fc, data, k=args.samples, seed=args.seed, split=args.split)
    if args.json:
        print(
            json.dumps(
                {
                    **res.metrics,
                    "split": args.split,
                    "samples": args.samples,
                    "windows": res.windows,
                    "sample_seconds": res.sample_seconds,
                    "checkpoint": str(where),
                }
            )
        )
    else:
        print(f"{args.dataset} {args.model} ({where}), K={args.samples}, {res.windows} {args.split} windows")
        for key, val in res.metrics.items():
            print(f"  {key.upper():6s} {val:.3f}")
        print(
            f"  sampling {res.sample_seconds:.2f} s for all windows "
            f"({1000 * res.sample_seconds / res.windows:.1f} ms per window of K={args.samples})"
        )
    return 0


def _sample(args: argparse.Namespace) -> int:
    import torch

    from anima.forecast.data import load_dataset
    from anima.forecast.viz import write_forecast_video

    torch.set_num_threads(args.threads)
    fc, _ = _load(args)
    data = load_dataset(args.dataset)
    n = len(data.test_windows)
    if not 0 <= args.index < n:
        raise ValueError(f"--index must be in [0, {n})")
    window = data.test_windows[args.index]
    past = window[None, : data.spec.t_his]
    k = fc.budget or args.samples
    gen = torch.Generator().manual_seed(args.seed)
    futures = fc.predict(past, k, gen)[0].numpy()
    write_forecast_video(
        args.output,
        window,
        futures,
        data.spec,
        layout=args.layout,
        title=f"{args.dataset} {args.model}: {data.test_names[args.index]}",
        max_show=args.show,
    )
    print(f"wrote {args.output} ({k} futures of test window {args.index}: {data.test_names[args.index]})")
    return 0


def _common(p: argparse.ArgumentParser, samples: bool = True) -> None:
    p.add_argument("--dataset", default="humaneva", choices=("humaneva", "cmu"))
    p.add_argument("--model", default="dlow", choices=("cvae", "dsf", "dlow"))
    p.add_argument("--run", default=None, help="run dir or checkpoint (default: the shipped checkpoint)")
    if samples:
        p.add_argument("--samples", type=int, default=50, help="K futures per window")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)


def register(subparsers: argparse._SubParsersAction) -> None:
    from anima.config import add_config_flags
    from anima.forecast.config import TrainConfig

    top = subparsers.add_parser("forecast", help="diverse human motion forecasting (CVAE, DSF, DLow)",
                                epilog="example: anima forecast eval --dataset humaneva --model dlow")
    sub = top.add_subparsers(dest="forecast_command", metavar="ACTION")
    top.set_defaults(func=lambda a: (top.print_help(), 2)[1])

    p = sub.add_parser("train", help="train a cvae, or dsf/dlow over a frozen cvae",
                       epilog="example: anima forecast train --dataset humaneva --model cvae --out runs/he-cvae")
    add_config_flags(p, TrainConfig)
    p.add_argument("--out", default=None, help="run directory (default runs/forecast-<dataset>-<model>-...)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last epoch")
    p.set_defaults(func=_train)

    p = sub.add_parser("eval", help="APD, ADE, FDE, MMADE, MMFDE on the test (or validation) windows",
                       epilog="example: anima forecast eval --dataset humaneva --model dlow --samples 50")
    _common(p)
    p.add_argument("--split", choices=("test", "val"), default="test",
                   help="val: the validation windows carved out of the training data (make choices there)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_eval)

    p = sub.add_parser("sample", help="render the K futures of one test window as stick figures",
                       epilog="example: anima forecast sample -o futures.mp4 --index 3")
    _common(p)
    p.add_argument("-o", "--output", required=True, type=Path, help="output .mp4 (or .gif)")
    p.add_argument("--index", type=int, default=0, help="test window index")
    p.add_argument("--layout", choices=("grid", "overlay"), default="grid")
    p.add_argument("--show", type=int, default=10, help="futures drawn (grid cells / overlaid)")
    p.set_defaults(func=_sample)


def main(argv: list[str] | None = None) -> int:
    """``anima forecast ...`` on its own (``argv`` without the leading ``forecast``), same error handling."""
    from anima.errors import CheckpointError, ConfigError, MalformedFileError

    parser = argparse.ArgumentParser(prog="python3 -m anima.forecast.commands")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["forecast", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args) or 0)
    except (MalformedFileError, ConfigError, CheckpointError, FileNotFoundError) as exc:
        print(f"anima forecast: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
