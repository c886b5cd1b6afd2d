"""The finished points of a sweep, one JSON record per line in ``DIR/points.jsonl``, appended and
flushed as each point completes, so an interrupted sweep resumes from DIR without rerunning them.
A last line cut short by the interruption is dropped on opening (that point runs again)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ecu_emulator.report.outputs import json_safe

FILE = "points.jsonl"


class Store:
    def __init__(self, out: Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / FILE
        self.records: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        raw = self.path.read_bytes()
        end = raw.rfind(b"\n") + 1
        if end < len(raw):  # an interrupted write: keep the complete lines only
            with self.path.open("r+b") as fh:
                fh.truncate(end)
        for line in raw[:end].splitlines():
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and isinstance(rec.get("key"), str):
                self.records[rec["key"]] = rec

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def add(self, rec: dict[str, Any]) -> None:
        line = json.dumps(json_safe(rec))  # key order kept: a reloaded record is the same record
        with self.path.open("a") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        back = json.loads(line)
        self.records[back["key"]] = back
