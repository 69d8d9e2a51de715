"""The results of a study on disk: a Parquet dataset of one file per task, and a manifest.

    DIR/study.yaml          the study file as run (copied; its SHA-256 is in the manifest)
    DIR/manifest.json       study, chunking, sessions (written when a session starts and ends)
    DIR/runs/part-NNNNNN.parquet   the rows of task NNNNNN (one row per run, column ``run``)
    DIR/tasks.jsonl         one line per finished task, appended: its runs, file, session, wall time

The part files are the record of what is finished: each is written atomically (a temporary file in
the same folder, fsynced, then :func:`os.replace`), so a sweep or a worker that dies loses at most
the tasks in flight, and finishing a task costs the same whatever the number of tasks before it
(one part and one appended line; nothing is rewritten).  The manifest is written atomically too.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import pyarrow as pa
import pyarrow.parquet as pq

from .runner import DERIVED_COLUMNS, METRIC_COLUMNS
from .study import MODEL_KEYS

__all__ = ["SCHEMA", "Store", "read_table"]

_STR = {"configuration", "planner", "error"}
_BOOL = {"feedforward", "completed", "assembly_mode_changed", *DERIVED_COLUMNS}
_INT = {"run", "sample", "saturated_steps", "n_steps"}
_PARAMS = ("run", "sample", "configuration", "planner", "feedforward", "pid_scale", "fx_N", "fy_N", "mz_Nm",
           "x0_m", "y0_m", "alpha0_rad", "x1_m", "y1_m", "alpha1_rad", "move_time_s", "hold_s",
           *(f"model_{kind}_{k}" for k in MODEL_KEYS for kind in ("scale", "offset")))


def _type(name: str) -> pa.DataType:
    if name in _STR:
        return pa.string()
    if name in _BOOL:
        return pa.bool_()
    if name in _INT:
        return pa.int64()
    return pa.float64()


#: The columns of the results table, in order (the same for every part, nulls where undefined).
SCHEMA = pa.schema([(n, _type(n)) for n in (*_PARAMS, *DERIVED_COLUMNS, *METRIC_COLUMNS)])


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Store:
    """The output folder of one study."""

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.parts = self.out / "runs"
        self.manifest_path = self.out / "manifest.json"
        self.tasks_path = self.out / "tasks.jsonl"

    def exists(self) -> bool:
        return self.manifest_path.exists()

    def create(self, study_file: Path, info: Mapping[str, Any]) -> dict[str, Any]:
        self.parts.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(self.out / "study.yaml", Path(study_file).read_bytes())
        m = {**info, "study_sha256": sha256(study_file), "sessions": [], "created": _now()}
        self.write_manifest(m)
        return m

    def manifest(self) -> dict[str, Any]:
        return json.loads(self.manifest_path.read_text())

    def write_manifest(self, m: Mapping[str, Any]) -> None:
        _atomic_write_bytes(self.manifest_path, (json.dumps(m, indent=1) + "\n").encode())

    def part_path(self, task: int) -> Path:
        return self.parts / f"part-{task:06d}.parquet"

    def finished(self, m: Mapping[str, Any]) -> set[int]:
        """The tasks (< the manifest's ``n_tasks``) whose part file exists: the record of what is done."""
        out = set()
        if self.parts.is_dir():
            for f in os.scandir(self.parts):
                name = f.name
                if name.startswith("part-") and name.endswith(".parquet") and name[5:-8].isdigit():
                    out.add(int(name[5:-8]))
        return {t for t in out if t < int(m["n_tasks"])}

    def log_task(self, entry: Mapping[str, Any]) -> None:
        """Append one finished task's line to tasks.jsonl (after its part is on disk)."""
        with open(self.tasks_path, "a") as f:
            f.write(json.dumps(dict(entry)) + "\n")

    def tasks(self) -> dict[int, dict[str, Any]]:
        """The lines of tasks.jsonl by task (the last line of a task rerun in a later session wins)."""
        out: dict[int, dict[str, Any]] = {}
        if self.tasks_path.exists():
            for line in self.tasks_path.read_text().splitlines():
                if line.strip():
                    e = json.loads(line)
                    out[int(e["task"])] = e
        return out

    def write_part(self, task: int, rows: Sequence[Mapping[str, Any]]) -> Path:
        table = pa.Table.from_pylist([{k: r.get(k) for k in SCHEMA.names} for r in rows], schema=SCHEMA)
        path = self.part_path(task)
        tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
        pq.write_table(table, tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        return path


def read_table(out: str | Path) -> pa.Table:
    """All finished rows of the study in ``out``, sorted by ``run``."""
    store = Store(out)
    files = [store.part_path(t) for t in sorted(store.finished(store.manifest()))]
    if not files:
        return SCHEMA.empty_table()
    t = pa.concat_tables([pq.read_table(f, schema=SCHEMA) for f in files])
    return t.sort_by("run")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")
