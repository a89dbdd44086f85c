"""The time series of every run a report shows, in one Parquet file (pyarrow) a data
scientist opens in one line::

    import pandas as pd
    runs = pd.read_parquet("out/traces.parquet")
    runs[(runs.experiment == "offload") & (runs.role == "design")].plot(x="t", y=["r", "output"])

One row per sample of one run (long format), the columns:

- ``experiment``: the key of the run's experiment in results.json (``offload``,
  ``offload_encoder16``, ``onload``, ``gain_f0.5`` ...); ``role``: ``design`` or
  ``comparison`` (the design the report compares with, ``headline.comparison_run``);
  ``design``: its name; ``joint``: 0 for a single-joint design (a multi-joint one: a series
  per joint, and the roles ``decentralised`` and ``comparison_decentralised`` too, :func:`arm_runs`);
- ``t`` [s], ``r`` (the reference), ``output`` (h(x), the controlled output: the angle q of
  the manipulator), ``y`` (the sensor's measurement), ``x0`` … (the plant's state),
  ``xhat0`` … (the observer's estimate x̂ used for u; ``xhat{n}`` is ξ̂_0), ``u`` (the
  applied input). Model units (radians for an angle), as the simulation ran them.

A diverged run is kept as it ran (its samples may be inf or NaN). The file's metadata
(``rftc``) names the generator and the units.

Size (issue 25): ``t``, ``r``, ``output``, ``y`` and ``u``, from which every number of the
report is recomputed (band, peak error, roughness, max |u|), are float64 as the run
computed them; the plant's state and the estimate (``x*``, ``xhat*``) are float32, 7
significant digits, far below any plot's resolution (a value beyond float32's range, a
diverged run past 3.4e38, is ±inf there; ``output`` and ``u`` keep it). Every float
column is written byte-stream-split (Parquet's encoding for floats: the bytes of equal
significance together) and zstd-compressed; labels are dictionary-encoded. The paper's
main job: 69.0 MB before, 28.6 MB after (bench/traces_size.py).
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable

import numpy as np

from rftc.designer.targets import BANNER_MARK

FILE = "traces.parquet"


def _columns(a: np.ndarray, k: int) -> np.ndarray:
    return np.asarray(a, dtype=float).reshape(k, -1)


def _single(a: np.ndarray) -> np.ndarray:
    """float32 of ``a``; beyond float32's range ±inf (a diverged run), without a warning."""
    with np.errstate(over="ignore"):
        return a.astype(np.float32)


def run_columns(experiment: str, role: str, name: str, traj, joint: int = 0) -> dict[str, np.ndarray]:
    """The columns of one run (``verification.reference_loop.Trajectory``)."""
    k = traj.t.size
    cols: dict[str, np.ndarray] = {
        "experiment": np.full(k, experiment, dtype=object),
        "role": np.full(k, role, dtype=object),
        "design": np.full(k, name, dtype=object),
        "joint": np.full(k, joint, dtype=np.int16),
        "t": np.asarray(traj.t, dtype=float),
        "r": _columns(traj.r, k)[:, 0],
        "output": _columns(traj.output, k)[:, 0],
        "y": _columns(traj.y, k)[:, 0],
    }
    for i, col in enumerate(_columns(traj.x, k).T):
        cols[f"x{i}"] = _single(col)
    for i, col in enumerate(_columns(traj.xhat, k).T if traj.xhat is not None else ()):
        cols[f"xhat{i}"] = _single(col)
    cols["u"] = _columns(traj.u, k)[:, 0]
    return cols


def suite_runs(suite) -> Iterable[tuple[str, str, str, object]]:
    """(experiment key, role, design name, trajectory) of every run the report shows."""
    from rftc.reporting.headline import comparison_run

    for comp in (*suite.comparisons, *suite.sweep.comparisons):
        yield comp.key, "design", suite.design.name, comp.design.traj
        yield comp.key, "comparison", suite.baseline.name, comparison_run(comp).traj


#: the arm study's variants as traces.parquet's roles (the headline's comparison is "comparison")
ARM_ROLES = {"design": "design", "linear": "comparison", "decentralised": "decentralised", "linear_decentralised": "comparison_decentralised"}


def arm_runs(study, design) -> Iterable[tuple[str, str, str, object, int]]:  # type: ignore[no-untyped-def]
    """(experiment, role, design name, trajectory, joint) of every run of a multi-joint
    study, one per joint: the state x is (q_j, q̇_j), the input τ_j; the arm's loop records
    no estimate, so there are no xhat columns. Experiment 3's runs are ``gain_f<f>``."""
    from types import SimpleNamespace

    names = {"design": design.name, "linear": design.baseline().name, "decentralised": design.name, "linear_decentralised": design.baseline().name}
    ts = float(design.spec.ts)
    runs = [(exp, label, run) for label, by_exp in study.runs.items() for exp, run in by_exp.items()]
    runs += [(f"gain_f{f:g}", "design", run) for f, run in study.gain.items()]
    for exp, label, run in runs:
        t = np.arange(run.tau.shape[0]) * ts
        for j in range(design.J):
            traj = SimpleNamespace(t=t, r=run.r[:, j, 0], output=run.q[:, j], y=run.y[:, j], x=run.x[:, 2 * j : 2 * j + 2], xhat=None, u=run.tau[:, j])
            yield exp, ARM_ROLES[label], names[label], traj, j


def study_parquet(study, design) -> bytes:  # type: ignore[no-untyped-def]
    """traces.parquet of a multi-joint build or report: every run of its study, per joint."""
    return parquet_bytes(table(arm_runs(study, design), {"design": design.name, "comparison": design.baseline().name, "joints": design.J}))


def table(runs: Iterable[tuple], metadata: dict[str, object] | None = None):
    """A ``pyarrow.Table`` of ``runs`` ((experiment, role, name, trajectory)); the columns a run
    lacks (another state size) are null there."""
    import pyarrow as pa

    parts = [run_columns(*run) for run in runs]
    names: list[str] = list(dict.fromkeys(name for part in parts for name in part))
    arrays = []
    for name in names:
        chunks = []
        for part in parts:
            k = part["t"].size
            chunks.append(part[name] if name in part else np.full(k, np.nan, dtype=np.float32 if name.startswith("x") else float))
        values = np.concatenate(chunks) if chunks else np.array([])
        if values.dtype == object:
            arrays.append(pa.array(values.tolist(), type=pa.string()).dictionary_encode())
        else:
            arrays.append(pa.array(values))
    meta = {"rftc": json.dumps({"generator": BANNER_MARK, "units": "model units (rad for an angle), t in s", **(metadata or {})})}
    return pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)


def parquet_bytes(tab) -> bytes:
    """``tab`` as Parquet: zstd; floats byte-stream-split, the rest dictionary-encoded."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    floats = [f.name for f in tab.schema if pa.types.is_floating(f.type)]
    others = [f.name for f in tab.schema if f.name not in floats]
    buf = io.BytesIO()
    pq.write_table(tab, buf, compression="zstd", use_dictionary=others, column_encoding=dict.fromkeys(floats, "BYTE_STREAM_SPLIT"))
    return buf.getvalue()


def suite_parquet(suite) -> bytes:
    """traces.parquet of a build or report: every run of ``suite``."""
    return parquet_bytes(table(suite_runs(suite), {"design": suite.design.name, "comparison": suite.baseline.name}))


def csv_as_parquet(path) -> bytes:
    """The CSV table at ``path`` (a sweep's runs.csv) as Parquet, the same rows and columns
    with the types pandas reads (``pd.read_parquet`` gives what ``pd.read_csv`` does)."""
    import pandas as pd
    import pyarrow as pa

    return parquet_bytes(pa.Table.from_pandas(pd.read_csv(path), preserve_index=False))


SWEEP_FOLDER = "traces"


def write_sweep_traces(out, rows: list[dict[str, object]]) -> None:
    """Take each row's time series (``sweep_runs.TRACE``) out of it and write it to
    ``OUT/traces/point<P>_r<K>.parquet`` (one file per run, so that a resumed sweep adds
    files and never rewrites one; ``pd.read_parquet(OUT / "traces")`` reads them all as one
    table). A row without a series (an uncertified point: nothing ran) writes nothing."""
    from pathlib import Path
    from types import SimpleNamespace

    from rftc.verification.studies.sweep_runs import TRACE

    folder = Path(out) / SWEEP_FOLDER
    folder.mkdir(exist_ok=True)
    for row in rows:
        series = row.pop(TRACE, None)
        if series is None:
            continue
        point, k = int(row["point"]), int(row["realisation"])  # type: ignore[call-overload]
        cols = run_columns(f"point{point}", "design", "", SimpleNamespace(**series))
        cols["point"] = np.full(cols["t"].size, point, dtype=np.int32)
        cols["realisation"] = np.full(cols["t"].size, k, dtype=np.int32)
        del cols["experiment"], cols["design"], cols["role"]
        tmp = folder / f".point{point}_r{k}.parquet.tmp"
        tmp.write_bytes(parquet_bytes(table_of(cols)))
        tmp.replace(folder / f"point{point}_r{k}.parquet")  # whole or absent, even when killed


def table_of(cols: dict[str, np.ndarray]):
    """A ``pyarrow.Table`` of one run's columns (strings dictionary-encoded)."""
    import pyarrow as pa

    arrays = [pa.array(v.tolist(), type=pa.string()).dictionary_encode() if v.dtype == object else pa.array(v) for v in cols.values()]
    return pa.Table.from_arrays(arrays, names=list(cols))
