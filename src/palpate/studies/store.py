"""The results of a sweep on disk: appended in chunks, atomically; resumable.

While a sweep runs, finished runs go to Parquet part files in a sidecar folder
``RESULTS.parquet.parts/`` (each written to a temporary name and renamed, so a part is whole or
absent). When every run is done, the parts are merged into ``RESULTS.parquet`` (again through a
temporary file and a rename) and the folder is removed. Runs are keyed by their ``run_id`` (the
hash of the scenario): a sweep started again with the same output runs only the missing ones.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np

from ..errors import PalpateInputError
from ..recordings.io import atomic_path, json_default

__all__ = ["ResultStore", "results_table"]

_MANIFEST = "manifest.json"


def _part_schema():
    import pyarrow as pa
    return pa.schema([("run_index", pa.int64()), ("run_id", pa.string()),
                      ("status", pa.string()), ("error", pa.string()),
                      ("metrics", pa.string()), ("elapsed", pa.float64())])


class ResultStore:
    """Finished runs of one sweep, kept beside ``output`` until the sweep completes.

    Parameters
    ----------
    output : Path
        The results file (``.parquet``).
    spec : SweepSpec
    flush_every : float
        Write a part file at least this often while runs finish [s]; the first finished runs
        are written at once.
    """

    def __init__(self, output: str | Path, spec, flush_every: float = 1.0):
        self.output = Path(output)
        if self.output.suffix.lower() not in (".parquet", ".pq"):
            raise PalpateInputError(f"{self.output}: the results table is written as Parquet "
                                    "(.parquet)")
        if not self.output.parent.is_dir():
            raise PalpateInputError(f"{self.output}: directory {self.output.parent} does "
                                    "not exist")
        self.parts = self.output.with_name(self.output.name + ".parts")
        self.spec = spec
        self.fingerprint = spec.metrics_fingerprint()
        self.flush_every = flush_every
        self._buffer: list[dict] = []
        self._last_flush = -math.inf  # the first results are written as soon as they come

    # --- reading what is done -------------------------------------------------------------
    def load(self) -> dict[str, dict]:
        """``{run_id: result}`` of the runs already done (from the parts, or a former output)."""
        done: dict[str, dict] = {}
        wanted = {r.run_id for r in self.spec.runs}
        if self.output.exists():
            done.update(self._read_output(wanted))
        if self.parts.is_dir():
            self._check_manifest()
            import pyarrow.parquet as pq
            for f in sorted(self.parts.glob("part-*.parquet")):
                t = pq.read_table(f).to_pylist()
                for row in t:
                    if row["run_id"] in wanted and row["run_id"] not in done:
                        done[row["run_id"]] = {"run_id": row["run_id"],
                                               "status": row["status"], "error": row["error"],
                                               "metrics": json.loads(row["metrics"])}
        return done

    def _check_manifest(self):
        m = self.parts / _MANIFEST
        try:
            info = json.loads(m.read_text())
        except (OSError, ValueError):
            info = {}
        if info.get("metrics") != self.fingerprint:
            raise PalpateInputError(f"{self.parts}: holds the runs of a sweep with other "
                                    "[metrics]; remove it or write to another output")

    def _read_output(self, wanted) -> dict:
        import pyarrow.parquet as pq
        try:
            table = pq.read_table(self.output)
        except Exception:
            return {}
        meta = table.schema.metadata or {}
        try:
            info = json.loads(meta.get(b"palpate", b"{}"))
        except ValueError:
            return {}
        if info.get("metrics_fingerprint") != self.fingerprint:
            return {}
        names = list(self.spec.metrics)
        if not all(n in table.column_names for n in names):
            return {}
        out = {}
        for row in table.to_pylist():
            if row["run_id"] in wanted:
                metrics = {n: _from_cell(row[n]) for n in names}
                out[row["run_id"]] = {"run_id": row["run_id"], "status": row["status"],
                                      "error": row["error"], "metrics": metrics}
        return out

    # --- appending ------------------------------------------------------------------------
    def add(self, results: list[dict]) -> None:
        """Buffer finished runs; write a part file when the last one is old enough."""
        self._buffer.extend(results)
        if time.monotonic() - self._last_flush >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the buffered runs as one part file (atomically)."""
        if not self._buffer:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq
        if not self.parts.is_dir():
            self.parts.mkdir(exist_ok=True)
        m = self.parts / _MANIFEST
        if not m.exists():
            with atomic_path(m) as tmp:
                tmp.write_text(json.dumps({"metrics": self.fingerprint,
                                           "spec": self.spec.name}))
        rows = self._buffer
        table = pa.table({
            "run_index": [r["index"] for r in rows],
            "run_id": [r["run_id"] for r in rows],
            "status": [r["status"] for r in rows],
            "error": [r["error"] for r in rows],
            "metrics": [json.dumps(r["metrics"], default=json_default) for r in rows],
            "elapsed": [float(r.get("elapsed", math.nan)) for r in rows],
        }, schema=_part_schema())
        name = f"part-{time.time_ns():020d}-{os.getpid()}.parquet"
        with atomic_path(self.parts / name) as tmp:
            pq.write_table(table, tmp)
        self._buffer = []
        self._last_flush = time.monotonic()

    def finish(self, df) -> Path:
        """Write the merged table atomically to the output and remove the parts folder."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        self.flush()
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = {"metrics_fingerprint": self.fingerprint, "spec": self.spec.source,
                "name": self.spec.name}
        table = table.replace_schema_metadata(
            {**(table.schema.metadata or {}),
             b"palpate": json.dumps(meta, default=json_default).encode()})
        with atomic_path(self.output) as tmp:
            pq.write_table(table, tmp)
        if self.parts.is_dir():
            shutil.rmtree(self.parts, ignore_errors=True)
        return self.output


def _from_cell(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, np.generic):
        return v.item()
    return v


def _column(values: list, kind: str | None = None):
    """A typed column: float64 for numbers (None as NaN), int64 for ints, bool, else object."""
    import pandas as pd
    present = [v for v in values if v is not None]
    if kind in ("float", "float-or-none"):
        return pd.array([math.nan if v is None else float(v) for v in values], dtype="float64")
    if kind == "int" and len(present) == len(values):
        return pd.array([int(v) for v in values], dtype="int64")
    if kind == "bool" or (present and all(isinstance(v, bool) for v in present)):
        if len(present) == len(values):
            return pd.array(values, dtype="bool")
        return pd.array(values, dtype="boolean")
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        if present and len(present) == len(values) and all(isinstance(v, int) for v in present):
            return pd.array(values, dtype="int64")
        return pd.array([math.nan if v is None else float(v) for v in values], dtype="float64")
    return pd.array([None if v is None else (v if isinstance(v, str) else json.dumps(v))
                     for v in values], dtype="object")


def results_table(spec, done: dict[str, dict]):
    """The results table of a sweep, one row per run in the spec's order.

    Columns: one per varied key (named as the key), the metrics (in ``[metrics]`` order),
    ``status`` ("ok" or "failed"), ``error`` and ``run_id``.  Runs not done yet are left out.
    """
    import pandas as pd
    runs = [r for r in spec.runs if r.run_id in done]
    kinds = spec.column_kinds()
    cols = {}
    for key in spec.varied:
        cols[key] = _column([r.values[key] for r in runs], kinds[key])
    for name in spec.metrics:
        if name in cols:
            continue
        cols[name] = _column([done[r.run_id]["metrics"].get(name) for r in runs])
    cols["status"] = pd.array([done[r.run_id]["status"] for r in runs], dtype="object")
    cols["error"] = pd.array([done[r.run_id]["error"] for r in runs], dtype="object")
    cols["run_id"] = pd.array([r.run_id for r in runs], dtype="object")
    return pd.DataFrame(cols)
