"""The campaign directory: ``campaign.json`` (the checked spec), ``parts/`` and ``results.parquet``.

Each chunk's rows are written as one parquet file in ``parts/`` the moment the chunk comes back
(written to a temporary name and renamed, so a kill leaves a whole part or none); the run ids
present in ``parts/`` are the runs done, which is what a resumed ``run`` skips. ``results.parquet``
is all parts merged, one row per run id, sorted by run id.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from autopilot.core.params import ConfigError

from .fly import METRICS
from .spec import CampaignSpec, spec_from_stored

SPEC_FILE = "campaign.json"
PARTS_DIR = "parts"
RESULTS_FILE = "results.parquet"


def schema(spec: CampaignSpec) -> pa.Schema:
    """Column types of the results table: ids, every sampled input, the metrics."""
    cols = [pa.field("run_id", pa.int64(), nullable=False), pa.field("seed", pa.int64(), nullable=False)]
    for name, dist in spec.inputs.items():
        cols.append(pa.field(name, pa.bool_() if name == "actuator_limits" else pa.float64()))
    cols += [pa.field(m, pa.float64()) for m in METRICS]
    cols += [pa.field("converged", pa.bool_(), nullable=False), pa.field("failure", pa.string(), nullable=False)]
    cols.append(pa.field("simulator", pa.string()))  # "batch" or "scalar": which one flew the run (fly.py)
    return pa.schema(cols)


def rows_to_table(spec: CampaignSpec, rows: list[dict[str, Any]]) -> pa.Table:
    sch = schema(spec)
    return pa.Table.from_pylist([{f.name: r.get(f.name) for f in sch} for r in rows], schema=sch)


def prepare_dir(out: Path, spec: CampaignSpec) -> None:
    """Create ``out`` for ``spec``, or check that it holds the same campaign (any run count)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / PARTS_DIR).mkdir(exist_ok=True)
    stored = out / SPEC_FILE
    if stored.exists():
        old = spec_from_stored(json.loads(stored.read_text(encoding="utf-8"))).identity()
        new = spec.identity()
        if _canonical(old) != _canonical(new):
            diff = sorted(k for k, v in new.items() if _canonical(old.get(k)) != _canonical(v))
            raise ConfigError(f"{out}: holds a different campaign (differs in {', '.join(diff)}); use another --out")
    write_atomic(stored, (json.dumps(spec.to_dict(), indent=2) + "\n").encode())


def _canonical(value) -> str:
    """JSON text, so NaN in a distribution compares equal to itself and tuples to lists."""
    return json.dumps(value, sort_keys=True)


def load_dir_spec(out: Path) -> CampaignSpec:
    path = Path(out) / SPEC_FILE
    if not path.exists():
        raise ConfigError(f"{out}: not a campaign directory (no {SPEC_FILE})")
    return spec_from_stored(json.loads(path.read_text(encoding="utf-8")))


def write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def write_part(out: Path, spec: CampaignSpec, rows: list[dict[str, Any]]) -> Path:
    """One chunk's rows as ``parts/runs-FIRST-COUNT-ID.parquet`` (atomic)."""
    ids = [r["run_id"] for r in rows]
    path = out / PARTS_DIR / f"runs-{min(ids):07d}-{len(ids)}-{uuid.uuid4().hex[:8]}.parquet"
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(rows_to_table(spec, rows), tmp)
    os.replace(tmp, path)
    return path


def part_files(out: Path) -> list[Path]:
    return sorted((out / PARTS_DIR).glob("runs-*.parquet"))


def done_run_ids(out: Path) -> set[int]:
    done: set[int] = set()
    for p in part_files(out):
        done.update(pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist())
    return done


def merge(out: Path, spec: CampaignSpec) -> pa.Table:
    """All parts as one table (one row per run id below ``spec.runs``, sorted), written to results.parquet."""
    tables = [pq.read_table(p, schema=schema(spec)) for p in part_files(out)]
    table = pa.concat_tables(tables) if tables else schema(spec).empty_table()
    seen: set[int] = set()
    keep = []
    for i, rid in enumerate(table.column("run_id").to_pylist()):
        if rid < spec.runs and rid not in seen:  # a run flown twice (never expected) is counted once
            seen.add(rid)
            keep.append(i)
    table = table.take(keep)
    table = table.take(pc.sort_indices(table, sort_keys=[("run_id", "ascending")]))
    tmp = out / f".{RESULTS_FILE}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, out / RESULTS_FILE)
    return table


def read_results(out: Path) -> pa.Table:
    path = Path(out) / RESULTS_FILE
    if not path.exists():
        raise ConfigError(f"{out}: no {RESULTS_FILE} (run the campaign first)")
    return pq.read_table(path)


def table_rows(table: pa.Table) -> list[dict[str, Any]]:
    return table.to_pylist()


def chunks(ids: Iterable[int], size: int) -> list[list[int]]:
    ids = list(ids)
    return [ids[i:i + size] for i in range(0, len(ids), size)]
