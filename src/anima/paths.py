"""Where data, shipped assets and pretrained weights live.

The data root is ``$ANIMA_DATA`` if set, else ``../shared/data`` relative to the working directory or to
this checkout, if such a folder exists. Nothing here ever returns a path relative to the working directory
without checking that it exists.
"""

from __future__ import annotations

import os
from pathlib import Path

ASSETS = Path(__file__).resolve().parent / "assets"
PRETRAINED = ASSETS / "pretrained"
MOCAP_ASSETS = ASSETS / "mocap"


def data_root() -> Path | None:
    """The shared data folder, or None when it cannot be found."""
    env = os.environ.get("ANIMA_DATA")
    if env:
        path = Path(env).expanduser()
        return path if path.is_dir() else None
    repo_root = Path(__file__).resolve().parents[2]
    for candidate in (Path.cwd() / ".." / "shared" / "data", repo_root / ".." / "shared" / "data"):
        if candidate.is_dir():
            return candidate.resolve()
    return None


def require_data(*parts: str) -> Path:
    """A path inside the data root; raises FileNotFoundError naming the dataset and how to get it."""
    from anima.datasets.registry import dataset_for_path

    dataset = dataset_for_path(parts)
    what = f"the {dataset.name} dataset ({dataset.title})" if dataset else "this data"
    get = f"`anima data fetch {dataset.name}` gets it" if dataset else "`anima data list` shows every dataset"
    root = data_root()
    if root is None:
        raise FileNotFoundError(f"no data folder for {what}: set $ANIMA_DATA or place the data at ../shared/data;"
                                f" {get} (`anima data list` shows what is where)")
    path = root.joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: {what} is missing or incomplete under {root}; {get}")
    return path
