"""The mission's event log: one time-stamped JSON object per line, append-only, flushed.

Everything the report shows can be rebuilt from it, and a live operator view can follow the
file while the mission runs (``tail -f``), so every line is written whole and flushed at once.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

EVENT_KINDS = (
    "start",
    "pose",
    "capture",
    "detection",
    "confirm",
    "reject",
    "fire",
    "replan",
    "blocked",
    "unsearched",
    "stranded",
    "recovered",
    "trapped",
    "viewpoint",
    "relook",
    "merge",
    "look_up",
    "look_back",
    "look_from_here",
    "look_through_door",
    "end",
)
"""What an event can be; ``kind`` of every line is one of these."""


def _plain(value: Any) -> Any:
    """JSON-ready: numpy scalars and arrays become Python numbers and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


class EventLog:
    """Append events to ``path`` (``events.jsonl``); also keeps them in memory for the report.

    Each event has ``sim_time_s`` (the simulation's clock), ``wall_time_s`` (seconds since the
    log was opened) and ``kind``; the rest is the kind's own fields.
    """

    def __init__(self, path: str | os.PathLike | None) -> None:
        self.path = Path(path) if path is not None else None
        self.events: list[dict] = []
        self._start = time.perf_counter()
        self._file = open(self.path, "a", encoding="utf-8") if self.path is not None else None

    def emit(self, kind: str, sim_time_s: float, **fields: Any) -> dict:
        if kind not in EVENT_KINDS:
            raise ValueError(f"unknown event kind {kind!r}; one of {EVENT_KINDS}")
        event = {
            "sim_time_s": round(float(sim_time_s), 4),
            "wall_time_s": round(time.perf_counter() - self._start, 3),
            "kind": kind,
            **_plain(fields),
        }
        self.events.append(event)
        if self._file is not None:
            self._file.write(json.dumps(event, sort_keys=True) + "\n")
            self._file.flush()
        return event

    def of_kind(self, *kinds: str) -> list[dict]:
        return [e for e in self.events if e["kind"] in kinds]

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> EventLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_events(path: str | os.PathLike) -> Iterator[dict]:
    """The events of a log file, in order (a torn last line from a crash is skipped)."""
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                return


def survivor_ids(events) -> set[int]:
    """The reported survivors' track ids, rebuilt from the log alone: every ``confirm``, less
    the tracks a ``merge`` folded into another (the kept one counts once it is confirmed), less
    confirmed tracks rejected at the end (``reject`` with ``what`` ``heated_surface``)."""
    survivors: set[int] = set()
    for event in events:
        kind = event["kind"]
        if kind == "confirm":
            survivors.add(event["survivor"])
        elif kind == "merge":
            survivors -= set(event["merged"])
            if event["confirmed"]:
                survivors.add(event["track"])
        elif kind == "reject" and event.get("what") == "heated_surface":
            survivors.discard(event["track"])
    return survivors
