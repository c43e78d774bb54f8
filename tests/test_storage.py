"""Trace and surface files: schema, provenance metadata, atomic writes, validation."""

from __future__ import annotations

import json
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import gpal
from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.traces import schema as trace_schema
from gpal.traces import storage
from gpal.traces.checks import trace_problem
from gpal.traces.schema import TRACE_SCHEMA
from gpal.traces.storage import (
    TraceError,
    read_metadata,
    read_surface,
    read_trace,
    to_table,
    validate_trace,
    write_surface,
    write_trace,
)
from gpal.trial.simulate import TrialConfig

Trial = tuple[Surface, TrialConfig, pd.DataFrame]


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_trace_round_trip_keeps_schema_and_values(tmp_path: Path, tiny_trace: Trial) -> None:
    _, config, trace = tiny_trace
    path = tmp_path / "trace.parquet"
    write_trace(trace, path, config.as_dict())
    schema = validate_trace(path)
    assert schema.remove_metadata().equals(TRACE_SCHEMA)
    back = read_trace(path)
    assert list(back.columns) == TRACE_SCHEMA.names
    pd.testing.assert_frame_equal(
        back[list(trace.columns)], trace, check_dtype=False, check_exact=True
    )
    assert back["step"].dtype == np.int32 and back["seed"].dtype == np.int64
    assert back["distance_3d_cum"].isna().all()  # no elevation on this surface


def test_trace_metadata_records_config_version_commit_and_libraries(
    tmp_path: Path, tiny_trace: Trial
) -> None:
    _, config, trace = tiny_trace
    path = tmp_path / "trace.parquet"
    write_trace(trace, path, config.as_dict())
    meta = read_metadata(path)
    assert meta["gpal.trial_config"] == json.loads(json.dumps(config.as_dict()))
    assert meta["gpal.trial_config"]["fit"]["iterations"] == 5
    assert meta["gpal.version"] == gpal.__version__
    libraries = meta["gpal.libraries"]
    for name in ("torch", "gpytorch", "numpy", "pandas", "pyarrow"):
        assert libraries[name] == metadata.version(name)
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(storage.__file__).parent,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    assert meta["gpal.git_commit"] == head
    assert len(head) == 40


def test_write_leaves_no_temporary_files(tmp_path: Path, tiny_trace: Trial) -> None:
    _, config, trace = tiny_trace
    out = tmp_path / "deep" / "er" / "trace.parquet"
    write_trace(trace, out, config.as_dict())
    write_trace(trace, out, config.as_dict())  # overwrite in place
    assert _listing(out.parent) == ["trace.parquet"]


def test_failed_write_leaves_old_file_and_no_temporary(
    tmp_path: Path, tiny_trace: Trial, monkeypatch: pytest.MonkeyPatch
) -> None:
    _, config, trace = tiny_trace
    out = tmp_path / "trace.parquet"
    write_trace(trace, out, config.as_dict())
    before = out.read_bytes()

    def killed(table: pa.Table, where: str) -> None:
        Path(where).write_bytes(b"PAR1 half a file")
        raise KeyboardInterrupt  # the job was killed mid-write

    monkeypatch.setattr(storage.pq, "write_table", killed)
    with pytest.raises(KeyboardInterrupt):
        write_trace(trace.iloc[:3], out, config.as_dict())
    assert _listing(tmp_path) == ["trace.parquet"]
    assert out.read_bytes() == before
    with pytest.raises(KeyboardInterrupt):
        write_trace(trace, tmp_path / "new.parquet", config.as_dict())
    assert _listing(tmp_path) == ["trace.parquet"]


def test_to_table_refuses_columns_outside_the_schema(tiny_trace: Trial) -> None:
    _, _, trace = tiny_trace
    with pytest.raises(TraceError, match="outside the schema"):
        to_table(trace.assign(extra=1.0))


def _one_line_naming(err: pytest.ExceptionInfo[TraceError], path: Path) -> str:
    message = str(err.value)
    assert "\n" not in message
    assert str(path) in message
    return message


def test_validate_rejects_a_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.parquet"
    with pytest.raises(TraceError) as err:
        validate_trace(path)
    assert "missing" in _one_line_naming(err, path)
    with pytest.raises(TraceError):
        read_trace(path)


def test_validate_rejects_a_wrong_schema(tmp_path: Path, tiny_trace: Trial) -> None:
    _, _, trace = tiny_trace
    table = to_table(trace)
    dropped = tmp_path / "dropped.parquet"
    pq.write_table(table.drop_columns(["loo_rmse"]), dropped)
    with pytest.raises(TraceError) as err:
        validate_trace(dropped)
    assert "loo_rmse" in _one_line_naming(err, dropped)

    retyped = tmp_path / "retyped.parquet"
    step64 = table.set_column(
        table.schema.get_field_index("step"), "step", table["step"].cast(pa.int64())
    )
    pq.write_table(step64, retyped)
    with pytest.raises(TraceError) as err:
        validate_trace(retyped)
    _one_line_naming(err, retyped)

    garbage = tmp_path / "garbage.parquet"
    garbage.write_bytes(b"not parquet at all")
    with pytest.raises(TraceError) as err:
        validate_trace(garbage)
    assert "unreadable" in _one_line_naming(err, garbage)


def _surface(elevation: bool) -> Surface:
    grid = Grid(np.array([-0.5, 0.0, 0.5]), np.array([1.0, 1.5, 2.0, 2.5]))
    truth = np.arange(12.0) / 7
    return Surface(
        "tiny_map",
        grid,
        truth,
        "uniform",
        0.02,
        elevation=np.linspace(-0.1, 0.1, 12) if elevation else None,
        metadata={"source": {"lamp": "a.tif"}, "size_km": 3.0},
    )


@pytest.mark.parametrize("elevation", [True, False])
def test_surface_round_trip(tmp_path: Path, elevation: bool) -> None:
    surface = _surface(elevation)
    path = tmp_path / "surface.parquet"
    write_surface(surface, path)
    assert _listing(tmp_path) == ["surface.parquet"]
    back = read_surface(path)
    assert back.name == surface.name
    np.testing.assert_array_equal(back.grid.x1, surface.grid.x1)
    np.testing.assert_array_equal(back.grid.x2, surface.grid.x2)
    np.testing.assert_array_equal(back.grid.coords, surface.grid.coords)
    np.testing.assert_array_equal(back.truth, surface.truth)
    if elevation:
        np.testing.assert_array_equal(back.elevation, surface.elevation)
    else:
        assert back.elevation is None
    assert (back.noise_model, back.noise_variance, back.units) == ("uniform", 0.02, "km")
    assert back.metadata == surface.metadata
    assert back.describe() == surface.describe()
    table = pq.read_table(path)
    assert table["i1"].to_pylist() == [c // 4 for c in range(12)]
    assert table["i2"].to_pylist() == [c % 4 for c in range(12)]


def test_read_surface_refuses_other_files(tmp_path: Path, tiny_trace: Trial) -> None:
    _, config, trace = tiny_trace
    with pytest.raises(TraceError, match="missing"):
        read_surface(tmp_path / "absent.parquet")
    trace_path = tmp_path / "trace.parquet"
    write_trace(trace, trace_path, config.as_dict())
    with pytest.raises(TraceError, match="not a gpal surface file"):
        read_surface(trace_path)


def older_trace(good: Path, out: Path, version: int = 1, seed: int | None = None) -> Path:
    """``good`` as a trace of schema ``version`` would be: without the later columns."""
    table = pq.read_table(good)
    keep = [c for c in table.column_names if c not in trace_schema.added_after(version)]
    table = table.select(keep)
    if seed is not None:
        index = table.schema.get_field_index("seed")
        table = table.set_column(index, table.schema.field(index), pa.array([seed] * len(table)))
    meta = {**table.schema.metadata, b"gpal.trace_schema_version": str(version).encode()}
    out.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table.replace_schema_metadata(meta), out)
    return out


def test_a_trace_of_schema_version_1_reads_with_the_newer_columns_null(
    good_trace: Path, tmp_path: Path
) -> None:
    old = older_trace(good_trace, tmp_path / "traces" / "v1.parquet")
    assert "mean_change" not in validate_trace(old).names
    back = read_trace(old)
    assert list(back.columns) == TRACE_SCHEMA.names
    assert back[list(trace_schema.ADDED_IN_VERSION[2])].isna().all().all()
    assert trace_problem(old) is None
    current = read_trace(good_trace)
    kept = [c for c in current.columns if c not in trace_schema.ADDED_IN_VERSION[2]]
    pd.testing.assert_frame_equal(back[kept], current[kept])


def test_a_trace_lacking_a_column_of_its_own_version_is_refused(
    good_trace: Path, tmp_path: Path
) -> None:
    path = older_trace(good_trace, tmp_path / "v2.parquet", version=1)
    table = pq.read_table(path)
    meta = {**table.schema.metadata, b"gpal.trace_schema_version": b"2"}
    pq.write_table(table.replace_schema_metadata(meta), path)
    with pytest.raises(TraceError) as err:
        validate_trace(path)
    assert "mean_change" in _one_line_naming(err, path)
    meta[b"gpal.trace_schema_version"] = b"99"
    pq.write_table(table.replace_schema_metadata(meta), path)
    with pytest.raises(TraceError, match="version 99"):
        validate_trace(path)
