"""``anima data list`` and ``anima data fetch NAME [--to DIR]``: what data anima uses, and getting it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _list(args: argparse.Namespace) -> int:
    from anima.datasets.fetch import check
    from anima.datasets.registry import DATASETS
    from anima.paths import data_root

    root = data_root()
    rows = []
    for d in DATASETS.values():
        status = check(d, root.joinpath(*d.folder), checksums=not args.quick) if root is not None else None
        rows.append({"name": d.name, "title": d.title, "folder": str(root.joinpath(*d.folder)) if root else
                     f"$ANIMA_DATA/{d.relative()}", "status": status.summary() if status else "absent (no data root)",
                     "complete": bool(status and status.complete), "license": d.license, "citation": d.citation,
                     "source": d.origin, "used_by": d.used_by,
                     "get": "registration: `anima data fetch " + d.name + "` prints the steps" if d.registration
                     else f"anima data fetch {d.name}"})
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"data root: {root if root else 'none found (set $ANIMA_DATA, or put the data at ../shared/data)'}")
    for row in rows:
        print(f"\n{row['name']}: {row['title']}\n  where:    {row['folder']}\n  status:   {row['status']}\n"
              f"  license:  {row['license']}\n  cite:     {row['citation']}\n  source:   {row['source']}\n"
              f"  used by:  {row['used_by']}\n  get it:   {row['get']}")
    return 0


def _fetch(args: argparse.Namespace) -> int:
    import os

    from tqdm import tqdm

    from anima.datasets.fetch import DownloadError, fetch
    from anima.datasets.registry import get_dataset
    from anima.paths import data_root

    dataset = get_dataset(args.name)
    to = args.to or data_root() or (Path(os.environ["ANIMA_DATA"]) if os.environ.get("ANIMA_DATA") else None)
    if to is None and not dataset.registration:
        raise FileNotFoundError("no data root: give --to DIR (then set ANIMA_DATA=DIR) or set $ANIMA_DATA")
    bars: dict[str, tqdm] = {}

    def progress(label: str, done: int, total: int) -> None:
        bar = bars.setdefault(label, tqdm(total=total if total > 0 else None, unit="B", unit_scale=True,
                                          desc=label.split("@")[0], disable=args.no_progress))
        bar.update(done - bar.n)

    try:
        folder = fetch(dataset, Path(to or "."), progress=progress)
    except DownloadError as exc:
        print(f"anima: {exc}")
        return 0 if dataset.registration else 1
    finally:
        for bar in bars.values():
            bar.close()
    print(f"{dataset.name}: complete at {folder}")
    if data_root() is None or Path(to).resolve() != data_root():
        print(f"anima reads data from $ANIMA_DATA: export ANIMA_DATA={Path(to).resolve()}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("data", help="list every dataset anima uses (present? complete?) and fetch them",
                       epilog="example: anima data list; anima data fetch eth_ucy --to ~/anima-data")
    data_sub = p.add_subparsers(dest="data_command", metavar="ACTION", required=True)
    q = data_sub.add_parser("list", help="where each dataset is looked for, whether it is complete, license, "
                            "citation, source", epilog="example: anima data list --quick")
    q.add_argument("--quick", action="store_true", help="compare file sizes only, no checksums")
    q.add_argument("--json", action="store_true", help="one JSON list")
    q.set_defaults(func=_list)
    q = data_sub.add_parser("fetch", help="download a dataset (checksums, resume, atomic unpack) or print the "
                            "steps when it needs a registration", epilog="example: anima data fetch cmu_rfc")
    q.add_argument("name", help="dataset name (anima data list)")
    q.add_argument("--to", type=Path, default=None, help="data root to fetch into (default: the current one)")
    q.add_argument("--no-progress", action="store_true", help="no download progress bar")
    q.set_defaults(func=_fetch)
