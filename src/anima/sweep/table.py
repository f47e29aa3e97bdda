"""The sweep's table: one row per run (its labels, status and evaluation scalars), as CSV and markdown."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from anima.atomic import atomic_write_text


def table_columns(rows: list[dict[str, Any]]) -> list[str]:
    """Every key of every row, in first-seen order (the labels and status come first in each row)."""
    return list(dict.fromkeys(k for row in rows for k in row))


def write_table(path: Path, rows: list[dict[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=table_columns(rows), restval="", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def markdown_table(rows: list[dict[str, Any]]) -> str:
    columns = table_columns(rows)

    def cell(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(row.get(c, "")) for c in columns) + " |" for row in rows]
    return "\n".join(lines)
