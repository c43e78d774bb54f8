"""The figure conventions: one look per (strategy, horizon), the same in every run."""

from __future__ import annotations

import matplotlib.colors
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gpal.figures.style import curves_by_config, strategy_colour
from gpal.strategies import REGISTRY, declared_configs

BUILT_IN = (
    "spiral", "boustrophedon", "gpal", "gpal_jump", "gpal_norm", "spiral_thinned", "gpal_disk"
)  # fmt: skip


def _curves(configs: list[tuple[str, str]]) -> pd.DataFrame:
    rows = [
        {"strategy": s, "horizon": h, "samples": n, "distance": n / 2, "rmse": 1.0 / n}
        for s, h in configs
        for n in (10, 20, 30)
    ]
    return pd.DataFrame(rows)


def _dash_pattern(line) -> tuple:
    return (
        line.get_color(),
        line.get_linestyle(),
        tuple(line._dash_pattern[1] or ()),
        line.get_marker(),
    )


def test_no_two_configurations_of_the_built_in_strategies_look_alike() -> None:
    assert set(BUILT_IN) <= set(REGISTRY)
    configs = list(declared_configs(*BUILT_IN))
    fig, axes = curves_by_config(
        _curves(configs), "rmse", lambda s, h: f"{s} {h}", ("samples", "distance (km)"), "RMSE"
    )
    looks = [_dash_pattern(line) for line in axes[0].get_lines()]
    plt.close(fig)
    assert len(looks) == len(configs) and len(set(looks)) == len(looks)


def test_a_configuration_looks_the_same_whatever_else_the_run_holds() -> None:
    def look_of(configs: list[tuple[str, str]], which: tuple[str, str]) -> tuple:
        fig, axes = curves_by_config(
            _curves(configs), "rmse", lambda s, h: f"{s} {h}", ("samples", "distance (km)"), "RMSE"
        )
        line = next(x for x in axes[0].get_lines() if x.get_label() == f"{which[0]} {which[1]}")
        look = _dash_pattern(line)
        plt.close(fig)
        return look

    alone = look_of([("gpal", "global")], ("gpal", "global"))
    among = look_of(list(declared_configs("gpal", "spiral")), ("gpal", "global"))
    assert alone == among


def test_identical_runs_are_one_point_marked_as_such_in_the_box_plots(
    tmp_path, make_surface, monkeypatch
) -> None:
    """Two seeds of a fixed path on a noiseless surface are one run: the box plot shows
    one point and says "2 identical runs" above the slot instead of an n of 2; a
    configuration whose seeds differ is drawn run by run."""
    import duckdb
    from conftest import CHEAP_FIT, small_database

    import gpal.figures.plots
    from gpal.trial.simulate import TrialConfig

    configs = [
        TrialConfig("tiny", strategy, horizon, seed=seed, n0=3, fit=CHEAP_FIT)
        for strategy, horizon in (("spiral", "1"), ("gpal", "1"))
        for seed in (0, 1)
    ]
    small_database(tmp_path, make_surface(7, noise="none"), configs)
    with duckdb.connect(str(tmp_path / "gpal.duckdb")) as con:  # every run converged,
        con.execute(  # gpal's seeds at the same sample (cheap fits on 49 cells rarely settle)
            "UPDATE metrics SET converged = true, samples_to_converge = 20, "
            "distance_to_converge = 2.0 + seed * (strategy = 'gpal')::INT, rmse_at_converge = 0.1"
        )
    figures = []
    monkeypatch.setattr(gpal.figures.plots, "save_figure", lambda fig, out: figures.append(fig))
    with duckdb.connect(str(tmp_path / "gpal.duckdb"), read_only=True) as con:
        summary = con.execute(
            "SELECT strategy, trials, distinct_runs, converged_trials FROM summary"
        ).df()
        gpal.figures.plots.plot_boxplots(con, "tiny", tmp_path / "box.png")
    assert dict(zip(summary.strategy, summary.distinct_runs, strict=True)) == {
        "gpal": 2,
        "spiral": 1,
    }
    samples, distance = figures[0].axes[:2]
    notes = [t.get_text() for t in samples.texts]
    assert sum("2 identical runs" in n for n in notes) == 1, notes  # spiral only
    labels = [t.get_text() for t in samples.get_xticklabels()]
    for ax in (samples, distance):  # gpal's two runs: two points even where their values tie
        drawn = [line for line in ax.lines if line.get_marker() == "." and len(line.get_xdata())]
        points = {int(line.get_xdata()[0]): len(line.get_xdata()) for line in drawn}
        assert points == {labels.index("spiral 1") + 1: 1, labels.index("gpal 1") + 1: 2}
    boxes = {  # each box in its strategy's colour, as the learning curves draw it
        label.split()[0]: matplotlib.colors.to_rgb(patch.get_facecolor())
        for label, patch in zip(labels, samples.patches, strict=True)
    }
    assert boxes == {s: matplotlib.colors.to_rgb(strategy_colour(s)) for s in ("gpal", "spiral")}
    assert boxes["gpal"] != boxes["spiral"]
    plt.close("all")


def test_an_example_says_best_trial_only_when_its_trial_converged(
    tmp_path, make_surface, monkeypatch
) -> None:
    """The example figure shows the strategy's best trial; where none of its trials
    converged, its title says it is the lowest final RMSE instead."""
    import duckdb
    from conftest import CHEAP_FIT, small_database

    import gpal.figures.plots
    from gpal.trial.simulate import TrialConfig

    config = TrialConfig("tiny", "gpal", "1", seed=0, n0=3, fit=CHEAP_FIT)
    small_database(tmp_path, make_surface(5), [config])
    figures = []
    monkeypatch.setattr(gpal.figures.plots, "save_figure", lambda fig, out: figures.append(fig))
    for converged in (False, True):
        with duckdb.connect(str(tmp_path / "gpal.duckdb")) as con:
            con.execute("UPDATE metrics SET converged = ?", [converged])
            gpal.figures.plots.plot_example(con, "tiny", "gpal", tmp_path / "example.png")
    titles = [fig._suptitle.get_text() for fig in figures]
    assert titles[0].endswith("(lowest final RMSE; none of its trials converged)"), titles
    assert titles[1].endswith("(best trial)"), titles
    plt.close("all")


def _data_points(ax) -> np.ndarray:
    """Display coordinates of every plotted point of ``ax`` (lines and scatters)."""
    points = [line.get_transform().transform(line.get_xydata()) for line in ax.lines]
    points += [c.get_offset_transform().transform(c.get_offsets()) for c in ax.collections]
    points = [p for p in points if len(p)]
    return np.concatenate(points) if points else np.empty((0, 2))


def test_every_figure_kind_keeps_its_legends_off_the_data_and_labels_its_axes(
    tmp_path, make_surface, monkeypatch
) -> None:
    """Every figure kind of a run (surfaces, learning curves, examples, box plots, the
    follow-up's curves), checked on the figure objects: no legend covers a plotted point,
    every data panel names both axes, and no two legend entries look alike."""
    import duckdb
    from conftest import CHEAP_FIT, small_database

    import gpal.figures.plots
    import gpal.studies.followup.figures
    from gpal.studies.followup.claims import label
    from gpal.trial.simulate import TrialConfig

    configs = [  # paths over every cell: no corner of a map is free of data
        TrialConfig("tiny", strategy, horizon, seed=0, n0=3, budget_samples=49, fit=CHEAP_FIT)
        for strategy, horizon in (("spiral", "1"), ("gpal", "1"), ("gpal", "global"))
    ]
    small_database(tmp_path, make_surface(7), configs)
    figures = []
    for module in (gpal.figures.plots, gpal.studies.followup.figures):
        monkeypatch.setattr(module, "save_figure", lambda fig, out: figures.append(fig))
    with duckdb.connect(str(tmp_path / "gpal.duckdb"), read_only=True) as con:
        gpal.figures.plots.plot_surfaces(con, tmp_path / "f.png")
        gpal.figures.plots.plot_learning_curves(con, "tiny", tmp_path / "c.png")
        gpal.figures.plots.plot_example(con, "tiny", "gpal", tmp_path / "e.png")
        gpal.figures.plots.plot_example(con, "tiny", "spiral", tmp_path / "s.png")
        gpal.figures.plots.plot_boxplots(con, "tiny", tmp_path / "b.png")
        gpal.studies.followup.figures.plot_mean_nrmse_curves(con, "tiny", tmp_path / "n.png", label)
    assert len(figures) == 6
    for fig in figures:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
        legends = [*fig.legends, *(ax.get_legend() for ax in panels if ax.get_legend())]
        for legend in legends:
            box = legend.get_window_extent(renderer)
            for ax in panels:
                points = _data_points(ax)
                inside = (
                    (points[:, 0] > box.x0) & (points[:, 0] < box.x1)
                    & (points[:, 1] > box.y0) & (points[:, 1] < box.y1)
                )  # fmt: skip
                assert not inside.any(), (fig._suptitle.get_text(), ax.get_title())
            looks = [(h.get_color(), h.get_linestyle()) for h in legend.legend_handles
                     if hasattr(h, "get_linestyle")]  # fmt: skip
            assert len(set(looks)) == len(looks), fig._suptitle.get_text()
        for ax in panels:
            if len(_data_points(ax)):
                assert ax.get_xlabel() and ax.get_ylabel(), (
                    fig._suptitle.get_text(),
                    ax.get_title(),
                )
    plt.close("all")


def test_a_noisy_surfaces_panel_is_the_field_its_first_seed_reads(tmp_path, make_surface) -> None:
    """surfaces.png draws a noisy surface as trial seed 0 observes it (not the truth
    again): the panel's values are that trial's y_obs at every cell it visited."""
    import duckdb
    from conftest import CHEAP_FIT, small_database

    from gpal.figures.plots import observed_field
    from gpal.trial.simulate import TrialConfig

    config = TrialConfig("tiny", "gpal", "1", seed=0, n0=3, fit=CHEAP_FIT)
    _, (trace,) = small_database(tmp_path, make_surface(7, noise="gaussian"), [config])
    with duckdb.connect(str(tmp_path / "gpal.duckdb"), read_only=True) as con:
        cells = con.execute("SELECT * FROM surface_cells ORDER BY cell").df()
        facts = con.execute("SELECT * FROM surfaces").df().iloc[0]
    field = observed_field(cells, facts, "tiny", config.base_seed, 0)
    np.testing.assert_allclose(field[trace.cell.to_numpy()], trace.y_obs.to_numpy())
    assert not np.allclose(field, cells.truth)


def test_a_figure_heading_names_a_field_only_where_the_surface_does_not() -> None:
    from gpal.figures.style import surface_heading

    assert surface_heading("parabola_noisy", "parabola f(x1, x2)") == "parabola_noisy"
    assert surface_heading("townsend", "Townsend function f(x1, x2)") == "townsend"
    assert surface_heading("lunar_6km", "LAMP on/off ratio") == "lunar_6km (LAMP on/off ratio)"
