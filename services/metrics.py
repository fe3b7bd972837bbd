"""``RUN_DIR/metrics.jsonl``: one JSON object a line, of kind episode, update, eval or event."""

from __future__ import annotations

import gzip
import json
import math
import time
from pathlib import Path
from typing import Any, Literal

Kind = Literal["episode", "update", "eval", "event"]


class MetricsLog:
    """Appends metric lines, flushing each: a line is written before what it reports is acked."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("a", encoding="utf-8")

    def write(self, kind: Kind, **fields: Any) -> dict[str, Any]:
        """Write one line; non-finite floats become null so every line stays valid JSON."""
        record = {"kind": kind, "time": round(time.time(), 3), **fields}
        self._file.write(json.dumps(_finite(record), separators=(",", ":")) + "\n")
        self._file.flush()
        return record

    def close(self) -> None:
        self._file.close()


def read_metrics(path: Path) -> list[dict[str, Any]]:
    """All lines of a metrics file (or its gzip archive, ``.gz``); a torn last line is ignored."""
    path = Path(path)
    raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
    records = []
    for line in raw.decode("utf-8").splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def episode_length(rec: dict[str, Any]) -> int | None:
    """An episode line's steps: the in-process loop logs them as "length", the learner "steps"."""
    return rec.get("length", rec.get("steps"))


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value
