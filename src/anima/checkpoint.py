"""Atomic, verified checkpoints for every trainer in anima.

A checkpoint is a ``torch.save`` payload wrapped with a SHA-256 of its bytes, written atomically.
Loading checks the digest, so a truncated or corrupted file raises :class:`CheckpointError` instead of
a pickle traceback or, worse, silently wrong weights.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.atomic import atomic_path
from anima.errors import CheckpointError

_MAGIC = b"ANIMACKPT1"


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The numpy and torch random states a run checkpoint stores, so that ``--resume`` continues exactly."""
    return {"numpy": rng.bit_generator.state, "torch": torch.get_rng_state()}


def restore_rng_state(rng: np.random.Generator, state: dict[str, Any]) -> None:
    """Put back the random states :func:`rng_state` stored: ``rng``'s and torch's global one."""
    rng.bit_generator.state = state["numpy"]
    torch.set_rng_state(state["torch"])


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Serialize ``payload`` (tensors, numbers, dicts, dataclass dicts) to ``path`` atomically."""
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    body = buffer.getvalue()
    digest = hashlib.sha256(body).digest()
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(_MAGIC + digest + body)
            f.flush()


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`, verifying its digest."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    raw = path.read_bytes()
    header = len(_MAGIC) + 32
    if len(raw) < header or not raw.startswith(_MAGIC):
        raise CheckpointError(f"{path}: not an anima checkpoint (bad header)")
    digest, body = raw[len(_MAGIC) : header], raw[header:]
    if hashlib.sha256(body).digest() != digest:
        raise CheckpointError(f"{path}: checkpoint is corrupt (checksum mismatch; truncated or modified)")
    try:
        return torch.load(io.BytesIO(body), map_location="cpu", weights_only=False)
    except Exception as exc:  # a valid digest with an unreadable body means a writer bug
        raise CheckpointError(f"{path}: checkpoint body unreadable: {exc}") from exc


def shipped_names(shipped_dir: Path) -> list[str]:
    """The names of the shipped checkpoints in ``shipped_dir`` (``<name>.pt``), sorted."""
    return sorted(p.stem for p in shipped_dir.glob("*.pt"))


def load_run_payload(run: str | Path, checkpoint_file: str, shipped_dir: Path) -> tuple[dict[str, Any], str]:
    """The payload behind a command's ``RUN`` argument and where it came from: ``"dir"`` (a run directory's
    ``checkpoint_file``), ``"file"`` (a checkpoint path) or ``"shipped"`` (a name in ``shipped_dir``)."""
    path = Path(run)
    if path.is_dir():
        if not (path / checkpoint_file).is_file():
            raise FileNotFoundError(f"{path}: no {checkpoint_file} (has this run saved a checkpoint yet?)")
        return load_checkpoint(path / checkpoint_file), "dir"
    if path.is_file():
        return load_checkpoint(path), "file"
    shipped = shipped_names(shipped_dir)
    if str(run) in shipped:
        return load_checkpoint(shipped_dir / f"{run}.pt"), "shipped"
    raise FileNotFoundError(f"{run}: not a run directory, checkpoint file or shipped name "
                            f"(shipped: {', '.join(shipped) or 'none yet'})")
