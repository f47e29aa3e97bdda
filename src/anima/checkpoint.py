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

import torch

from anima.atomic import atomic_path
from anima.errors import CheckpointError

_MAGIC = b"ANIMACKPT1"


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
