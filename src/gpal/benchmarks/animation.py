"""How much CPU does an animation cost? One trial rendered as `gpal animate` renders it.

Renders one trial of a results database (by default the strategy's best, as
`snakemake animations` picks it) with :func:`gpal.figures.animate.animate_trial`, the function
`gpal animate` calls, at :data:`gpal.figures.animate.MAX_FRAMES` frames (fewer only if the trial
has fewer samples), and records the CPU seconds of its three phases:

- ``replay``: the posterior after each frame's sample, from the trace (no refit);
- ``draw``: the figure, drawn once, and each frame's changing artists;
- ``encode``: the GIF (one palette, every frame mapped onto it).

CPU seconds are this process's user + system time (``time.process_time``: the machine
may be shared, and wall time would count other jobs); ``process`` is the whole
process's so far (the same clock since the process started), imports and the database
read included. The record names the machine: CPU model, cores, load average. Writes a
Markdown page and a JSON record, and the GIF beside them (to look at)::

    gpal bench animation --database results/gpal.duckdb --surface parabola \\
        --strategy gpal --out results/benchmarks/animation.md
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import duckdb

from gpal.benchmarks.machine import describe
from gpal.figures.animate import MAX_FRAMES, animate_trial
from gpal.files import write_text

#: The target: CPU seconds for a render of :data:`gpal.figures.animate.MAX_FRAMES` frames.
TARGET_SECONDS = 10.0


def run(
    con: duckdb.DuckDBPyConnection,
    surface: str,
    strategy: str,
    out: Path,
    horizon: str | None = None,
    seed: int | None = None,
) -> dict[str, object]:
    """Render the trial to ``out`` with a ``.gif`` suffix, write ``out`` (Markdown) and
    its ``.json`` sibling; return the record."""
    load_start = os.getloadavg()
    wall = time.perf_counter()
    rendered = animate_trial(con, surface, strategy, out.with_suffix(".gif"), horizon, seed)
    wall = time.perf_counter() - wall
    render = sum(rendered.cpu_seconds.values())
    full = rendered.frames == MAX_FRAMES
    record: dict[str, object] = {
        "trial": {"surface": surface, "strategy": strategy, "horizon": rendered.horizon,
                  "seed": rendered.seed},
        "frames": rendered.frames,
        "cpu_seconds": {**{k: round(v, 2) for k, v in rendered.cpu_seconds.items()},
                        "render": round(render, 2), "process": round(time.process_time(), 2)},
        "wall_seconds": round(wall, 2),
        "target": {"cpu_seconds": TARGET_SECONDS, "frames": MAX_FRAMES,
                   "met": (render <= TARGET_SECONDS) if full else None},
        "gif_bytes": out.with_suffix(".gif").stat().st_size,
        "machine": {**describe(),
                    "load_average_start": [round(v, 2) for v in load_start],
                    "load_average_end": [round(v, 2) for v in os.getloadavg()]},
    }  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out.with_suffix(".json"), json.dumps(record, indent=1) + "\n")
    write_text(out, markdown(record))
    return record


def summary(record: dict[str, object]) -> str:
    """One line: the frames, the CPU seconds per phase, the target, the machine."""
    cpu = record["cpu_seconds"]
    machine = record["machine"]
    target = record["target"]
    assert isinstance(cpu, dict) and isinstance(machine, dict) and isinstance(target, dict)
    met = {True: "met", False: "NOT met", None: f"not judged: not {target['frames']} frames"}
    return (
        f"{record['frames']} frames: replay {cpu['replay']:.1f} + draw {cpu['draw']:.1f} + "
        f"encode {cpu['encode']:.1f} = {cpu['render']:.1f} CPU s (process {cpu['process']:.1f}); "
        f"target {target['cpu_seconds']:g} s for {target['frames']} frames "
        f"{met[target['met']]}; {machine['cpu_model']}, {machine['cores']} cores, load "
        f"{machine['load_average_start'][0]:.2f} at start"
    )


def markdown(record: dict[str, object]) -> str:
    """The record as a short page: what was rendered, where the CPU went, on what."""
    trial = record["trial"]
    cpu = record["cpu_seconds"]
    assert isinstance(trial, dict) and isinstance(cpu, dict)
    rows = "\n".join(f"| {name} | {cpu[name]:.2f} |" for name in cpu)
    return (
        "# The CPU cost of one animation\n\n"
        f"`gpal animate` of {trial['surface']}/{trial['strategy']}, horizon "
        f"{trial['horizon']}, seed {trial['seed']}: {record['frames']} frames, "
        f"{record['gif_bytes']} bytes of GIF, {record['wall_seconds']:.1f} s wall.\n\n"
        "CPU seconds of this process (user + system); `render` is the sum of the three "
        "phases, `process` the whole process (imports and the database read included).\n\n"
        f"| phase | CPU s |\n|---|---|\n{rows}\n\n{summary(record)}.\n"
    )
