"""The figure conventions: one look per (strategy, horizon), the same in every run."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from gpal.figures import curves_by_config
from gpal.strategies import REGISTRY, declared_configs

BUILT_IN = ("spiral", "boustrophedon", "gpal", "gpal_jump", "gpal_norm")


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
