"""Surfaces a rover maps: analytic benchmarks and raster crops, as truth on a grid.

A :class:`Surface` is a grid, a noiseless truth per cell, an optional elevation, and
the noise model that turns the truth into what the rover observes. Noise is drawn
per trial seed (one fixed noisy value per cell, so re-visits read the same value),
see :meth:`Surface.observed`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from gpal.data.grid import RAVEL_ORDER, Grid

NoiseModel = Literal["none", "gaussian", "uniform"]
NOISE_MODELS: tuple[str, ...] = ("none", "gaussian", "uniform")
LAMP_FILE = "Shoemaker_250mLAMP-OnOffRatio.tif"
DEM_FILE = "Shoemaker_LOLA_240m_DEM.tif"


def parabola(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Convex bowl, minimum 0 at the origin."""
    return x1**2 + x2**2


def townsend(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """The Townsend function: smooth, many local minima."""
    return -(np.cos((x1 - 0.1) * x2) ** 2) - x1 * np.sin(3 * x1 + x2)


#: Each analytic benchmark: its formula, the half width of its square domain, and the
#: paper's grid spacing (a catalog entry's ``dx`` may choose another).
ANALYTIC: dict[str, tuple[Callable[[np.ndarray, np.ndarray], np.ndarray], float, float]] = {
    "parabola": (parabola, 1.0, 0.1),
    "townsend": (townsend, 2.5, 0.1),
}


class SurfaceError(ValueError):
    """A surface cannot be built; the message names the problem and the fix."""


@dataclass(frozen=True)
class SurfaceSpec:
    """Everything needed to build one named surface (pure data, from the catalog).

    A ``raster`` surface is a square crop of side ``size_km`` of band ``band`` of
    ``raster_file``, centred on the 3-D mean rule or on the cell holding
    ``centre_xy_m``, with the elevation of ``dem_file`` when one is given.
    """

    name: str
    kind: Literal["parabola", "townsend", "raster"]
    noise_model: NoiseModel = "none"
    noise_variance: float = 0.0
    size_km: float = 3.0
    raster_file: str | None = None
    band: int = 1
    raster_crs: str | None = None
    centre_xy_m: tuple[float, float] | None = None
    dem_file: str | None = None
    max_missing_fraction: float = 0.0
    dx: float | None = None  # an analytic benchmark's spacing; None: the paper's

    def __post_init__(self) -> None:
        if self.noise_model not in NOISE_MODELS:
            raise SurfaceError(
                f"surface {self.name!r}: unknown noise model {self.noise_model!r}; "
                f"use one of {', '.join(NOISE_MODELS)}"
            )
        if not np.isfinite(self.noise_variance):
            raise SurfaceError(
                f"surface {self.name!r}: noise variance {self.noise_variance} is not a finite "
                "number; use a variance >= 0 (0.02 in the paper)"
            )
        if self.noise_variance < 0:
            raise SurfaceError(
                f"surface {self.name!r}: noise variance {self.noise_variance} is negative; "
                "use a variance >= 0 (0.02 in the paper)"
            )
        if self.size_km <= 0:
            raise SurfaceError(f"surface {self.name!r}: size_km must be > 0, got {self.size_km}")
        if self.kind == "raster" and not self.raster_file:
            raise SurfaceError(f"surface {self.name!r}: a raster surface needs its raster file")
        if self.kind != "raster":
            _, half_width, _ = ANALYTIC[self.kind]
            cells = 2 * half_width / self.spacing
            if not (np.isfinite(cells) and abs(cells - round(cells)) < 1e-9 and cells >= 1):
                raise SurfaceError(
                    f"surface {self.name!r}: dx {self.dx} does not divide the side "
                    f"{2 * half_width:g} of the {self.kind} grid into whole cells: use e.g. "
                    f"{ANALYTIC[self.kind][2]} or 0.25"
                )

    @property
    def spacing(self) -> float:
        """The grid spacing of an analytic benchmark: ``dx``, else the paper's."""
        return self.dx if self.dx is not None else ANALYTIC[self.kind][2]

    @property
    def is_raster(self) -> bool:
        """Built from raster files (needs them at build time), not from a formula."""
        return self.kind == "raster"


class CatalogError(SurfaceError):
    """A catalog entry does not follow catalog.schema.yaml; the message names entry and key."""


CATALOG_FILE = Path(__file__).with_name("catalog.yaml")
CATALOG_SCHEMA_FILE = Path(__file__).with_name("catalog.schema.yaml")
#: Surface names are path components and Snakemake wildcards.
SURFACE_NAME = re.compile(r"^[a-z0-9_]+$")


def catalog_entries(extra: Mapping[str, Mapping[str, object]] | None = None) -> dict[str, dict]:
    """The catalog's entries as plain data, ``extra`` merged over the shipped file.

    An ``extra`` entry with a new name adds a surface; one with an existing name
    overrides the keys it gives (e.g. ``{"lunar_3km": {"dem": "other.tif"}}``). Every
    merged entry is validated against catalog.schema.yaml; the first problem raises
    :class:`CatalogError` with one line naming the entry and the key.
    """
    import jsonschema

    from gpal.yaml_files import read_yaml

    entries = read_yaml(CATALOG_FILE)
    if extra is not None and not isinstance(extra, Mapping):
        raise CatalogError("catalog: extension must be a mapping of surface name -> entry")
    for name, entry in (extra or {}).items():
        if not isinstance(entry, Mapping):
            raise CatalogError(f"catalog: surface {name!r}: the entry must be a mapping of keys")
        entries[name] = {**entries.get(name, {}), **entry}
    validator = jsonschema.Draft202012Validator(read_yaml(CATALOG_SCHEMA_FILE))
    for name, entry in entries.items():
        if not SURFACE_NAME.match(str(name)):
            raise CatalogError(
                f"catalog: surface name {name!r} is not valid: use lower-case letters, "
                "digits and underscores"
            )
        errors = list(validator.iter_errors(entry))
        unknown = [e for e in errors if e.validator == "additionalProperties"]
        error = unknown[0] if unknown else jsonschema.exceptions.best_match(errors)
        if error is not None:
            where = ".".join(str(part) for part in error.absolute_path) or "entry"
            message = " ".join(error.message.split())
            raise CatalogError(
                f"catalog: surface {name!r}: {where}: {message}: fix the entry "
                "(keys and values: src/gpal/data/catalog.schema.yaml)"
            )
    return entries


def spec_from_entry(name: str, entry: Mapping[str, object]) -> SurfaceSpec:
    """The :class:`SurfaceSpec` of one validated catalog entry."""
    centre = entry.get("centre", "mean_3d")
    centre_xy = None if centre == "mean_3d" else (float(centre["x_m"]), float(centre["y_m"]))  # type: ignore[index]
    return SurfaceSpec(
        name,
        entry["kind"],  # type: ignore[arg-type]
        noise_model=entry.get("noise_model", "none"),  # type: ignore[arg-type]
        noise_variance=float(entry.get("noise_variance", 0.0)),  # type: ignore[arg-type]
        size_km=2.0 * float(entry.get("half_width_km", 1.5)),  # type: ignore[arg-type]
        raster_file=entry.get("raster"),  # type: ignore[arg-type]
        band=int(entry.get("band", 1)),  # type: ignore[call-overload]
        raster_crs=entry.get("crs"),  # type: ignore[arg-type]
        centre_xy_m=centre_xy,
        dem_file=entry.get("dem"),  # type: ignore[arg-type]
        max_missing_fraction=float(entry.get("max_missing_fraction", 0.0)),  # type: ignore[arg-type]
        dx=float(entry["dx"]) if "dx" in entry else None,  # type: ignore[arg-type]
    )


def load_catalog(extra: Mapping[str, Mapping[str, object]] | None = None) -> dict[str, SurfaceSpec]:
    """Every surface of the catalog (the shipped file, ``extra`` merged over it), by name;
    an entry the schema lets through but that cannot be built (e.g. a ``dx`` that does not
    divide the grid) is a :class:`CatalogError` too."""
    specs = {}
    for name, entry in catalog_entries(extra).items():
        try:
            specs[name] = spec_from_entry(name, entry)
        except CatalogError:
            raise
        except SurfaceError as err:
            raise CatalogError(f"catalog: {err}") from None
    return specs


#: The shipped catalog: the paper's six surfaces (docs/algorithm.md "Surfaces").
CATALOG: dict[str, SurfaceSpec] = load_catalog()


@dataclass(frozen=True)
class Surface:
    """A gridded scalar field: truth per cell plus how observations are corrupted."""

    name: str
    grid: Grid
    truth: np.ndarray
    noise_model: NoiseModel = "none"
    noise_variance: float = 0.0
    elevation: np.ndarray | None = None
    units: str = "km"
    metadata: dict[str, object] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return self.grid.size

    @property
    def argmin_cell(self) -> int:
        """Cell of the noiseless truth's minimum (the global-minimum reference)."""
        return int(np.nanargmin(self.truth))

    def observed(self, rng: np.random.Generator) -> np.ndarray:
        """One noisy value per cell: the field this trial's rover reads."""
        if self.noise_model == "none" or self.noise_variance == 0:
            return self.truth.copy()
        sd = float(np.sqrt(self.noise_variance))
        if self.noise_model == "gaussian":
            noise = rng.normal(0.0, sd, self.size)
        else:  # "uniform": what the authors' scripts did (docs/algorithm.md D1)
            noise = rng.uniform(0.0, sd, self.size)
        return self.truth + noise

    def describe(self) -> dict[str, object]:
        """Facts about the grid for file metadata."""
        return {
            "name": self.name,
            "shape": list(self.grid.shape),
            "cells": self.size,
            "dx": self.grid.dx,
            "units": self.units,
            "origin": [float(self.grid.x1[0]), float(self.grid.x2[0])],
            "ravel": RAVEL_ORDER,
            "noise_model": self.noise_model,
            "noise_variance": self.noise_variance,
            **self.metadata,
        }


def _axis(lo: float, hi: float, dx: float) -> np.ndarray:
    n = round((hi - lo) / dx) + 1
    return np.round(np.linspace(lo, hi, n), 12)


#: The LAMP product's pixel (km), with which :func:`nominal_cells` counts a raster crop.
LAMP_PIXEL_KM = 0.25


def nominal_cells(spec: SurfaceSpec) -> int:
    """Cells of a surface's grid from its spec alone, without reading a raster (a crop is
    counted as if its pixels were LAMP's 250 m, before missing cells are dropped). A
    trial's cost grows with it, so job priorities and cluster run times are sized by it."""
    if spec.kind == "raster":
        per_side = round(spec.size_km / LAMP_PIXEL_KM) + 1
    else:
        _, half_width, _ = ANALYTIC[spec.kind]
        per_side = round(2 * half_width / spec.spacing) + 1
    return per_side**2


def build_surface(spec: SurfaceSpec, raw_files: dict[str, Path] | None = None) -> Surface:
    """Build the surface ``spec`` describes; raster surfaces need their file paths
    (``raw_files["lamp"]`` the mapped field, ``raw_files["dem"]`` the DEM if any)."""
    if spec.is_raster:
        return _raster_surface(spec, raw_files or {})
    formula, half_width, _ = ANALYTIC[spec.kind]
    axis = _axis(-half_width, half_width, spec.spacing)
    grid = Grid(axis, axis)
    truth = formula(grid.coords[:, 0], grid.coords[:, 1])
    return Surface(
        spec.name,
        grid,
        truth,
        spec.noise_model,
        spec.noise_variance,
        metadata={"formula": spec.kind},
    )


def _raster_surface(spec: SurfaceSpec, raw_files: dict[str, Path]) -> Surface:
    from gpal.data.lunar import crop_lunar  # rasterio is only needed for raster surfaces

    needed = ("lamp", "dem") if spec.dem_file else ("lamp",)
    missing = [name for name in needed if name not in raw_files]
    if missing:
        raise SurfaceError(
            f"surface {spec.name!r} needs the raw {' and '.join(missing)} raster(s): "
            "pass --raw-dir DIR (a folder holding them, searched recursively)"
        )
    dem = raw_files["dem"] if spec.dem_file else None
    crop = crop_lunar(
        raw_files["lamp"],
        dem,
        spec.size_km,
        lamp_crs=spec.raster_crs,
        max_missing_fraction=spec.max_missing_fraction,
        band=spec.band,
        centre_xy_m=spec.centre_xy_m,
    )
    source = {"lamp": Path(raw_files["lamp"]).name}
    if dem is not None:
        source["dem"] = Path(dem).name
    elevation = crop.elevation_km
    return Surface(
        spec.name,
        Grid(crop.x1, crop.x2),
        crop.truth.ravel().astype(np.float64),
        noise_model=spec.noise_model,
        noise_variance=spec.noise_variance,
        elevation=None if elevation is None else elevation.ravel().astype(np.float64),
        metadata={
            "source": source,
            "size_km": spec.size_km,
            "centre_pixel": {"col": crop.centre_col, "row": crop.centre_row},
            "centre_xy_m": list(crop.centre_xy_m),
            "crs": crop.crs_wkt,
            "x1": "east, km from the crop centre (LAMP column * dx)",
            "x2": "km from the crop centre (LAMP row * dx)",
        },
    )


def find_raw_files(
    raw_dir: Path | None,
    spec: SurfaceSpec,
    dem: Path | None = None,
    raster: Path | None = None,
) -> dict[str, Path]:
    """Locate the spec's raster files by name anywhere under ``raw_dir``.

    ``raster`` and ``dem``, when given, are the files to use instead of searching for
    ``spec.raster_file`` and ``spec.dem_file`` (the pipeline names them, since a
    derived DEM lives outside the raw folder). The DEM is only looked for if the
    spec has one.
    """
    found: dict[str, Path] = {}
    wanted = [("lamp", spec.raster_file, raster, "--raster")]
    if spec.dem_file:
        wanted.append(("dem", spec.dem_file, dem, "--dem"))
    for key, filename, given, flag in wanted:
        if given is not None:
            if not Path(given).is_file():
                raise SurfaceError(f"{flag} file {given} does not exist: pass an existing file")
            found[key] = Path(given)
            continue
        hits = sorted(Path(raw_dir).rglob(str(filename))) if raw_dir is not None else []
        if not hits:
            raise SurfaceError(
                f"raw file {filename} not found under {raw_dir}: point --raw-dir at a folder "
                "that holds it (e.g. a mirror of the upstream data)"
            )
        found[key] = hits[0]
    return found
