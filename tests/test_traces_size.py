"""traces.parquet's size (issue 25): the columns the report's numbers come from stay float64,
the plant's state and the estimate are float32, floats are byte-stream-split under zstd."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from rftc.reporting.traces import parquet_bytes, table


def _trajectory(k=20000, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(k) * 1e-4
    r = 0.087 * np.sin(2 * np.pi * t)
    q = r + 1e-5 * np.cumsum(rng.standard_normal(k)) / np.sqrt(k)
    x = np.column_stack([q, np.gradient(q, 1e-4)])
    xhat = np.column_stack([q + 1e-7 * rng.standard_normal(k), x[:, 1], rng.standard_normal((k, 3))])
    u = 1e-4 * rng.standard_normal(k)
    return SimpleNamespace(t=t, r=np.column_stack([r, r, r]), x=x, xhat=xhat, y=q, u=u, output=q)


def test_metric_columns_are_exact_and_states_float32():
    traj = _trajectory()
    data = parquet_bytes(table([("offload", "design", "paper", traj)]))
    back = pq.read_table(io.BytesIO(data))
    kinds = {f.name: f.type for f in back.schema}
    for name in ("t", "r", "output", "y", "u"):
        assert kinds[name] == pa.float64(), name
    for name in ("x0", "x1", "xhat0", "xhat4"):
        assert kinds[name] == pa.float32(), name
    # what the report recomputes is bit for bit the run's: the error band, max |u|
    frame = back.to_pandas()
    assert np.array_equal(frame.output - frame.r, traj.output - traj.r[:, 0])
    assert np.array_equal(frame.u, traj.u)
    # the estimate to float32's 2^-24 relative rounding, no further
    assert np.allclose(frame.xhat0, traj.xhat[:, 0], rtol=2**-24, atol=0)
    encodings = {
        pq.ParquetFile(io.BytesIO(data)).metadata.row_group(0).column(i).path_in_schema: pq.ParquetFile(io.BytesIO(data))
        .metadata.row_group(0)
        .column(i)
        .encodings
        for i in range(back.num_columns)
    }
    assert "BYTE_STREAM_SPLIT" in encodings["u"] and "BYTE_STREAM_SPLIT" in encodings["xhat0"]


def test_the_file_is_well_under_plain_zstd_of_float64():
    traj = _trajectory()
    tab = table([("offload", "design", "paper", traj)])
    # what main wrote: every float column float64 as the run computed it, plain zstd
    wide = tab
    for i, f in enumerate(tab.schema):
        if f.name.startswith("x"):
            source = traj.x if f.name[1].isdigit() else traj.xhat
            wide = wide.set_column(i, f.name, pa.array(source[:, int(f.name.lstrip("xhat"))]))
    plain = io.BytesIO()
    pq.write_table(wide, plain, compression="zstd")
    # measured when written: 0.41 of it for these noise-like signals
    assert len(parquet_bytes(tab)) < 0.7 * plain.tell()


def test_a_diverged_state_beyond_float32_is_inf_and_the_output_keeps_it():
    traj = _trajectory(k=100)
    traj.x[50:, 0] = 1e221
    traj.output = traj.x[:, 0].copy()
    frame = pq.read_table(io.BytesIO(parquet_bytes(table([("gain_f5", "comparison", "paper_gpic", traj)])))).to_pandas()
    assert np.isinf(frame.x0[60]) and frame.output[60] == 1e221
