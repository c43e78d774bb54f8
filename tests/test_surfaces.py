"""Surfaces: benchmark grids and values, noise models, seeding, and the two lunar crops."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from gpal.data.grid import RAVEL_ORDER, Grid
from gpal.data.surfaces import (
    CATALOG,
    Surface,
    SurfaceError,
    SurfaceSpec,
    build_surface,
    find_raw_files,
)
from gpal.trial.seeding import stream

SD = float(np.sqrt(0.02))  # 0.1414...


def cell_at(surface: Surface, x1: float, x2: float) -> int:
    hit = np.flatnonzero(
        np.isclose(surface.grid.coords[:, 0], x1) & np.isclose(surface.grid.coords[:, 1], x2)
    )
    assert hit.size == 1, f"no single cell at ({x1}, {x2})"
    return int(hit[0])


def test_parabola_grid_and_values() -> None:
    s = build_surface(CATALOG["parabola"])
    assert s.grid.shape == (21, 21)
    assert s.size == 441 == s.truth.shape[0]
    assert s.grid.dx == pytest.approx(0.1)
    assert s.grid.x1[0] == pytest.approx(-1.0) and s.grid.x1[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.diff(s.grid.x2), 0.1, atol=1e-12)
    assert s.truth[cell_at(s, 0.0, 0.0)] == pytest.approx(0.0, abs=1e-15)
    assert s.truth[cell_at(s, 1.0, 1.0)] == pytest.approx(2.0)
    assert s.truth[cell_at(s, -1.0, 0.5)] == pytest.approx(1.25)
    assert s.truth[cell_at(s, 0.3, -0.4)] == pytest.approx(0.25)
    assert s.truth.min() == pytest.approx(0.0, abs=1e-15)
    assert s.truth.max() == pytest.approx(2.0)
    assert s.argmin_cell == 220 == s.grid.index(10, 10)
    assert s.noise_model == "none"


def test_townsend_grid_and_values() -> None:
    s = build_surface(CATALOG["townsend"])
    assert s.grid.shape == (51, 51)
    assert s.size == 2601
    assert s.grid.x1[0] == pytest.approx(-2.5) and s.grid.x2[-1] == pytest.approx(2.5)
    # -cos^2((x1 - 0.1) x2) - x1 sin(3 x1 + x2), evaluated by hand
    known = {
        (0.0, 0.0): -1.0,
        (1.0, 0.0): -1.1411200080598671,
        (0.1, 1.0): -1.0963558185417193,
        (-2.5, 2.5): 1.443587295932748,
        (2.5, -2.5): 1.4753837072916003,
        (-1.2, 0.7): -0.6637830400723626,
    }
    for (x1, x2), value in known.items():
        assert s.truth[cell_at(s, x1, x2)] == pytest.approx(value, abs=1e-12), (x1, x2)
    assert np.all(np.isfinite(s.truth))


def test_catalog_noisy_variants_use_zero_mean_gaussian_variance_002() -> None:
    for name in ("parabola_noisy", "townsend_noisy"):
        spec = CATALOG[name]
        assert (spec.noise_model, spec.noise_variance) == ("gaussian", 0.02)
    for name in ("parabola", "townsend", "lunar_3km", "lunar_6km"):
        assert CATALOG[name].noise_model == "none"


def _flat(noise: str, n: int = 200) -> Surface:
    grid = Grid(np.arange(float(n)), np.arange(float(n)))
    return Surface("flat", grid, np.zeros(grid.size), noise, 0.02)  # type: ignore[arg-type]


def test_gaussian_noise_has_mean_zero_sd_01414() -> None:
    noise = _flat("gaussian").observed(np.random.default_rng(1))  # 40 000 draws
    assert abs(noise.mean()) < 4 * SD / np.sqrt(noise.size)
    assert noise.std() == pytest.approx(SD, rel=0.02)
    assert noise.min() < 0 < noise.max()


def test_uniform_noise_is_on_zero_to_sd() -> None:
    noise = _flat("uniform").observed(np.random.default_rng(1))
    assert noise.min() >= 0.0
    assert noise.max() < SD
    assert noise.mean() == pytest.approx(SD / 2, rel=0.02)  # +0.071
    assert noise.std() == pytest.approx(SD / np.sqrt(12), rel=0.02)  # 0.041


def test_noiseless_observation_is_the_truth_copied() -> None:
    s = build_surface(CATALOG["parabola"])
    seen = s.observed(np.random.default_rng(0))
    np.testing.assert_array_equal(seen, s.truth)
    seen[0] = 99.0
    assert s.truth[0] != 99.0


def test_noisy_field_is_fixed_by_seed() -> None:
    s = build_surface(CATALOG["parabola_noisy"])

    def field(seed: int) -> np.ndarray:
        return s.observed(stream(0, s.name, seed, "noise"))

    np.testing.assert_array_equal(field(4), field(4))
    assert not np.allclose(field(4), field(5))
    assert not np.allclose(field(4), s.truth)
    other_base = s.observed(stream(1, s.name, 4, "noise"))
    assert not np.allclose(field(4), other_base)


def test_spec_validation_names_the_problem() -> None:
    with pytest.raises(SurfaceError, match="unknown noise model 'pink'"):
        SurfaceSpec("x", "parabola", "pink")  # type: ignore[arg-type]
    with pytest.raises(SurfaceError, match="negative"):
        SurfaceSpec("x", "parabola", "gaussian", -0.1)
    with pytest.raises(SurfaceError, match="size_km"):
        SurfaceSpec("x", "raster", size_km=0, raster_file="r.tif")


def test_describe_states_ravel_and_units() -> None:
    info = build_surface(CATALOG["townsend_noisy"]).describe()
    assert info["ravel"] == RAVEL_ORDER
    assert info["units"] == "km"
    assert info["cells"] == 2601 and info["shape"] == [51, 51]
    assert info["noise_model"] == "gaussian" and info["noise_variance"] == 0.02
    assert info["origin"] == [pytest.approx(-2.5), pytest.approx(-2.5)]


def test_lunar_needs_raw_files() -> None:
    with pytest.raises(SurfaceError, match="--raw-dir"):
        build_surface(CATALOG["lunar_3km"])


def test_find_raw_files_missing_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(SurfaceError, match=re.escape("Shoemaker_250mLAMP-OnOffRatio.tif")):
        find_raw_files(tmp_path, CATALOG["lunar_3km"])


@pytest.mark.parametrize(
    ("name", "cells", "side", "lamp_max"),
    [("lunar_3km", 169, 13, 1.0780), ("lunar_6km", 625, 25, 1.1330)],
)
def test_lunar_crops(shared_data: Path, name: str, cells: int, side: int, lamp_max: float) -> None:
    spec = CATALOG[name]
    try:
        raw = find_raw_files(shared_data, spec)
    except SurfaceError:
        pytest.skip(f"shared rasters not found under {shared_data} (set GPAL_RAW_MIRROR)")
    s = build_surface(spec, raw)
    assert s.size == cells
    assert s.grid.shape == (side, side)
    assert s.grid.dx == pytest.approx(0.25)
    assert not np.isnan(s.truth).any()
    assert s.elevation is not None and not np.isnan(s.elevation).any()
    assert s.truth.min() == pytest.approx(0.6288, abs=5e-5)
    assert s.truth.max() == pytest.approx(lamp_max, abs=5e-5)
    np.testing.assert_allclose(s.grid.coords[s.argmin_cell], [1.0, 0.5], atol=1e-9)
    assert s.elevation[s.argmin_cell] == pytest.approx(0.04, abs=0.01)
    assert s.noise_model == "none"
    np.testing.assert_array_equal(s.observed(np.random.default_rng(0)), s.truth)
    assert s.describe()["centre_pixel"] == {"col": 105, "row": 106}


def test_find_raw_files_takes_an_explicit_dem(tmp_path: Path) -> None:
    spec = CATALOG["lunar_3km"]
    (tmp_path / "raw").mkdir()
    (tmp_path / "raw" / spec.raster_file).write_bytes(b"x")
    dem = tmp_path / "derived" / "my_dem.tif"
    with pytest.raises(SurfaceError, match=r"--dem file .*my_dem\.tif does not exist"):
        find_raw_files(tmp_path / "raw", spec, dem)
    dem.parent.mkdir()
    dem.write_bytes(b"x")
    found = find_raw_files(tmp_path / "raw", spec, dem)
    assert found == {"dem": dem, "lamp": tmp_path / "raw" / spec.raster_file}
