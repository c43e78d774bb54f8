"""`gpal animate`: the replayed posterior is the trial's own, and the GIF has its frames.

- Replaying a trace (its samples, its recorded hyperparameters, no refit) gives back the
  trace's global RMSE at every model, in paper mode (a refit at every sample) and in
  fast mode (exact appends between refits).
- The GIF has one frame per sample, or ``--max-frames`` evenly spaced ones; the render
  prints progress lines, and the report page embeds the GIF.
- The pictures show something in every frame: the last frame's variance map has
  structure (its own colour scale), and the initial walk's frames are not blank panels.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import CHEAP_FIT, small_database
from PIL import Image
from workflow_runs import run_gpal

from gpal.database.build import build_database
from gpal.figures.animate import frame_steps, replay
from gpal.figures.frames import MAX_SCALE_RATIO, variance_scale
from gpal.gp.schedule import FitSettings
from gpal.trial.simulate import TrialConfig, run_trial

#: Seconds a render may take on a loaded machine (it needs a few when the machine is idle).
SLOW = 600


@pytest.mark.parametrize(
    "fit", [CHEAP_FIT, FitSettings(mode="fast", iterations=5, dense_until=4)], ids=["paper", "fast"]
)
def test_replay_gives_back_the_traces_rmse(make_surface, fit: FitSettings) -> None:
    surface = make_surface(7)
    trace = run_trial(surface, TrialConfig("tiny", "gpal", "1", seed=2, n0=3, fit=fit))
    if fit.mode == "fast":
        assert not trace.refit.fillna(True).all()  # some samples are exact appends
    frames = replay(trace, surface.grid.coords, list(range(len(trace))))
    for frame, expected in zip(frames, trace.rmse_true, strict=True):
        if np.isnan(expected):
            assert frame.mean is None
        else:
            assert frame.mean is not None
            rmse = float(np.sqrt(np.mean((frame.mean - surface.truth) ** 2)))
            assert rmse == pytest.approx(expected, rel=1e-8, abs=1e-12), frame.step


def test_frames_are_every_sample_or_evenly_spaced() -> None:
    assert frame_steps(5, 10) == [0, 1, 2, 3, 4]
    steps = frame_steps(1301, 120)
    assert len(steps) == 120 and steps[0] == 0 and steps[-1] == 1300
    assert max(np.diff(steps)) - min(np.diff(steps)) <= 1


def test_a_frames_variance_scale_holds_its_variance_between_round_steps() -> None:
    assert variance_scale(np.array([3e-4, 0.0021, 0.03])) == (2e-4, 0.05)
    assert variance_scale(np.array([0.002, 0.002])) == (1e-3, 2e-3)  # never empty
    bottom, top = variance_scale(np.array([0.0, 0.4]))  # a variance rounded to 0
    assert top == 0.5 and bottom == pytest.approx(0.5 / MAX_SCALE_RATIO)


def test_animate_writes_a_gif_and_its_page(good_trace: Path, tmp_path: Path) -> None:
    root = good_trace.parent.parent
    database = root / "gpal.duckdb"
    build_database([good_trace], [root / "surfaces" / "tiny.parquet"], database)
    gif, page, short = tmp_path / "a.gif", tmp_path / "a.html", tmp_path / "b.gif"
    args = ["animate", "--database", str(database), "--surface", "tiny", "--strategy", "gpal"]
    result = run_gpal(*args, "--out", str(gif), "--html", str(page), cwd=tmp_path, timeout=SLOW)
    assert result.returncode == 0, result.stderr
    assert "(100%)" in result.stderr and "frame 13/13" in result.stderr
    with Image.open(gif) as image:
        assert image.n_frames == 13  # the tiny trial's 13 samples
    assert "data:image/gif;base64," in page.read_text()
    result = run_gpal(*args, "--out", str(short), "--max-frames", "4", cwd=tmp_path, timeout=SLOW)
    assert result.returncode == 0, result.stderr
    with Image.open(short) as image:
        assert image.n_frames == 4


#: The middle half of a map panel, as (left, top, right, bottom) fractions of a frame:
#: b) the posterior mean (top right) and c) the posterior variance (bottom left).
PANEL_MIDDLES = {"mean": (0.68, 0.17, 0.82, 0.34), "variance": (0.16, 0.65, 0.30, 0.82)}


def panel_middle(gif: Path, frame: int, panel: str) -> np.ndarray:
    """The RGB pixels of the middle of ``panel`` in frame ``frame`` of ``gif`` (-1: the
    last): (n, 3)."""
    with Image.open(gif) as image:
        image.seek(frame % image.n_frames)
        rgb = image.convert("RGB")
        left, top, right, bottom = PANEL_MIDDLES[panel]
        width, height = rgb.size
        box = (
            round(left * width),
            round(top * height),
            round(right * width),
            round(bottom * height),
        )
        return np.asarray(rgb.crop(box)).reshape(-1, 3).astype(int)


@pytest.fixture(scope="module")
def trial_database(make_surface, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The database of one 25-sample trial on a 7 x 7 grid, fitted as the study fits
    (models from the 4th sample; at the end its variance is far below the first models')."""
    root = tmp_path_factory.mktemp("trial_database")
    config = TrialConfig("tiny", "gpal", "1", seed=0, n0=3, fit=FitSettings(mode="fast"))
    database, _ = small_database(root, make_surface(7), [config])
    return database


@pytest.fixture(scope="module")
def trial_gif(trial_database: Path) -> Path:
    """That trial rendered by `gpal animate`."""
    gif = trial_database.parent / "a.gif"
    args = ["animate", "--database", str(trial_database), "--surface", "tiny", "--strategy", "gpal"]
    result = run_gpal(*args, "--out", str(gif), cwd=trial_database.parent, timeout=SLOW)
    assert result.returncode == 0, result.stderr
    return gif


def test_the_last_frames_variance_map_has_structure(trial_gif: Path) -> None:
    pixels = panel_middle(trial_gif, -1, "variance")
    coloured = pixels[pixels.max(axis=1) - pixels.min(axis=1) > 40]  # not black, white, grey
    colours, counts = np.unique(coloured, axis=0, return_counts=True)
    assert (counts >= 0.01 * len(pixels)).sum() >= 3, colours[counts >= 0.01 * len(pixels)]


def test_the_initial_walks_frames_are_not_blank(trial_gif: Path) -> None:
    for panel in ("mean", "variance"):
        pixels = panel_middle(trial_gif, 0, panel)
        white = (pixels.min(axis=1) > 240).mean()
        assert white < 0.5, f"{panel}: {white:.0%} of its middle is white"


def test_bench_animation_writes_its_record(trial_database: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench" / "animation.md"
    args = ["bench", "animation", "--database", str(trial_database), "--surface", "tiny"]
    result = run_gpal(*args, "--out", str(out), cwd=tmp_path, timeout=SLOW)
    assert result.returncode == 0, result.stderr
    record = json.loads(out.with_suffix(".json").read_text())
    assert record["frames"] == 25 and record["target"]["met"] is None  # not 120 frames
    cpu = record["cpu_seconds"]
    assert set(cpu) == {"replay", "draw", "encode", "render", "process"}
    assert cpu["render"] == pytest.approx(cpu["replay"] + cpu["draw"] + cpu["encode"], abs=0.02)
    assert record["machine"]["cores"] >= 1 and record["machine"]["cpu_model"]
    assert "25 frames: replay" in result.stdout and "25 frames: replay" in out.read_text()
    with Image.open(out.with_suffix(".gif")) as image:
        assert image.n_frames == 25


def test_an_unknown_trial_is_one_line(good_trace: Path, tmp_path: Path) -> None:
    root = good_trace.parent.parent
    database = root / "gpal.duckdb"
    build_database([good_trace], [root / "surfaces" / "tiny.parquet"], database)
    out = tmp_path / "a.gif"
    result = run_gpal("animate", "--database", str(database), "--surface", "tiny",
                      "--strategy", "spiral", "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "no trial of spiral on tiny" in result.stderr and not out.exists()
