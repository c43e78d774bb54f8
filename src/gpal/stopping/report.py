"""The stopping report: every stopping rule on every trace of a run (``gpal stopping``).

Writes ``stopping.md`` (the split, the chosen parameters, the goal on the held-out
trials, per surface and strategy), its CSV twin (per rule, surface and strategy, held-out
seeds), a CSV of every (rule, trial) outcome of both halves, and a figure of the lag of
each stop against its excess true RMSE. How stops are judged:
:mod:`gpal.stopping.evaluation`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from gpal.database.read import connect_read_only
from gpal.files import write_csv, write_text
from gpal.stopping.evaluation import (
    CHOOSE,
    GOAL_EXCESS,
    GOAL_FALSE_STOPS,
    GOAL_LAG,
    GOAL_WITHIN_SHARE,
    HELD_OUT,
    Evaluation,
    evaluate,
    load_trials,
)
from gpal.stopping.figures import goal_table, surface_table
from gpal.studies.pages import Part, markdown
from gpal.studies.paper.values import run_facts

GOAL_TEXT = (
    f"**Goal** (on the held-out trials of the evaluated strategies): a stop within "
    f"{100 * GOAL_LAG:.0f} % of the truth-based convergence sample in at least "
    f"{100 * GOAL_WITHIN_SHARE:.0f} % of the converged trials, a median excess true RMSE "
    f"of at most {100 * GOAL_EXCESS:.0f} %, and false stops in at most "
    f"{100 * GOAL_FALSE_STOPS:.0f} % of the trials."
)
TERMS_TEXT = (
    "A rule *stops* a trial when it fires before the trial's last sample; a rule that never "
    "fires stops at the end of the trace. *lag*: stop sample minus the truth-based "
    "convergence sample (converged trials; `lag_q25`, `lag_q75` its quartiles). "
    "*within_20pct*: the share of converged trials stopped within 20 % of their "
    "convergence sample. *excess*: true RMSE at the stop over the RMSE at convergence, "
    "minus 1. *saved*: samples and distance left of the full trace. *false_stops*: the share "
    "of trials stopped before their convergence sample, or at all in a trial that never "
    "converged. *meets_goal*: the share of trials that converged and were stopped within 20 % "
    "of convergence, not before it, with at most 10 % excess, or never converged and were "
    "not stopped. Rules read only the truth-free columns of a trace "
    "(`gpal.stopping.SIGNAL_COLUMNS`); a rule whose signals a trace does not record "
    "(a trace of schema version < 2) is not evaluated on it (`evaluated` < `trials`)."
)


def limits(row: Mapping[str, object]) -> str:
    """Which of the goal's conditions a rule misses on the held-out trials, with values."""
    missed = []
    within, excess, false = row["within_20pct"], row["excess_median_pct"], row["false_stops"]
    if not row["evaluated"]:
        return "no held-out trial records its signals"
    if not row["converged"]:
        return "no held-out trial it was evaluated on converged, so lag and excess are unmeasured"
    if within is None or excess is None or false is None:
        return "a goal figure is missing"
    if within < GOAL_WITHIN_SHARE:  # type: ignore[operator]
        missed.append(
            f"stops within 20 % of convergence in {100 * within:.0f} % of converged trials"
        )  # type: ignore[operator]
    if excess > 100 * GOAL_EXCESS:  # type: ignore[operator]
        missed.append(f"median excess RMSE {excess:.1f} %")
    if false > GOAL_FALSE_STOPS:  # type: ignore[operator]
        missed.append(f"false stops in {100 * false:.0f} % of trials")  # type: ignore[operator]
    return "; ".join(missed) or "none"


def verdict(goals: pd.DataFrame) -> str:
    """One sentence: which rules reach the goal, or the best one and what limits it."""
    reached = goals[goals.goal_reached]
    if len(reached):
        return f"Goal reached on the held-out trials by: {', '.join(reached.rule)}."
    ranked = goals.dropna(subset=["meets_goal"])
    if ranked.empty:
        return "No rule could be evaluated: the traces record none of their signals."
    best = ranked.sort_values(["meets_goal", "false_stops"], ascending=[False, True]).iloc[0]
    return (
        f"No rule reaches the goal on the held-out trials. The best, {best.rule} "
        f"({100 * best.meets_goal:.0f} % of held-out trials meet it), misses: {limits(best)}."
    )


def split_text(evaluation: Evaluation) -> str:
    seeds = evaluation.split
    choose = [s for s in sorted(seeds) if seeds[s] == CHOOSE]
    held = [s for s in sorted(seeds) if seeds[s] == HELD_OUT]
    return (
        f"**Held-out split.** The seeds of the evaluated strategies "
        f"({', '.join(evaluation.strategies)}), sorted, alternate: seeds {choose} (even ranks) "
        f"chose each rule's parameters (the candidate values of `stopping.evaluation` in the "
        f"config), maximising the share of their trials that meet the goal; seeds {held} "
        "(odd ranks) are held out, and every figure below is measured on them only. No "
        "parameter was chosen on a held-out trial. The trials of other strategies chose "
        "nothing and are all reported."
    )


def plot_lag_excess(evaluation: Evaluation, out: Path) -> None:
    """Lag (% of the convergence sample) against excess true RMSE (%), one panel per rule,
    held-out converged trials of the evaluated strategies, the goal's box shaded."""
    from gpal.figures.style import add_note, plt, save_figure

    frame = evaluation.outcomes
    held = frame[
        (frame.half == HELD_OUT)
        & frame.strategy.isin(evaluation.strategies)
        & frame.evaluable.astype(bool)
        & frame.converged.astype(bool)
    ]
    rules = list(evaluation.chosen.rule)
    surfaces = sorted(frame.surface.unique())
    colours = dict(zip(surfaces, plt.get_cmap("tab10").colors, strict=False))
    lag = 100 * held.lag_fraction.astype(float)
    excess = 100 * held.excess.astype(float)
    xlim = (-100.0, max(200.0, 1.2 * float(lag.max())) if len(lag) else 200.0)
    ylim = (min(-50.0, 1.2 * float(excess.min())) if len(excess) else -50.0,
            max(1000.0, 1.2 * float(excess.max())) if len(excess) else 1000.0)  # fmt: skip
    fig, axes = plt.subplots(1, len(rules), figsize=(3.6 * len(rules), 3.6), squeeze=False)
    notes = []
    for ax, rule in zip(axes[0], rules, strict=True):
        mine = held[held.rule == rule]
        goal_lag, goal_excess = 100 * GOAL_LAG, 100 * GOAL_EXCESS
        ax.fill_between([0, goal_lag], ylim[0], goal_excess, color="0.88", lw=0, zorder=0)
        ax.axvline(0, color="0.5", lw=0.8)
        for surface, group in mine.groupby("surface"):
            ax.scatter(
                100 * group.lag_fraction.astype(float),
                100 * group.excess.astype(float),
                s=14,
                color=colours[surface],
                label=surface,
                alpha=0.8,
            )
        ax.set_xscale("symlog", linthresh=20)
        ax.set_yscale("symlog", linthresh=10)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_title(rule, fontsize=10)
        ax.set_xlabel("lag (% of the convergence sample)")
        if not len(mine):
            notes.append(f"{rule}: no held-out converged trial records its signals")
    axes[0][0].set_ylabel("excess true RMSE at the stop (%)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    for ax in axes[0][1:]:
        more = ax.get_legend_handles_labels()
        for handle, name in zip(*more, strict=True):
            if name not in labels:
                handles.append(handle)
                labels.append(name)
    if handles:
        fig.legend(handles, labels, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    fig.suptitle(
        "Stops on held-out converged trials of "
        f"{', '.join(evaluation.strategies)}; shaded: the goal (stop not before convergence, "
        f"at most {100 * GOAL_LAG:.0f} % after it, at most {100 * GOAL_EXCESS:.0f} % excess RMSE)",
        fontsize=9,
    )
    fig.tight_layout()
    add_note(fig, notes)
    save_figure(fig, out)


def write_stopping_report(
    database: Path,
    settings: Mapping[str, object],
    out_md: Path,
    out_csv: Path,
    out_trials: Path,
    out_figure: Path,
) -> Evaluation:
    """Evaluate every rule on the database's traces (``settings``: the config's
    ``stopping`` section) and write the report, its CSVs and the figure."""
    spec = dict(settings.get("evaluation", {}))  # type: ignore[call-overload]
    with connect_read_only(database) as con:
        trials = load_trials(con)
        facts = run_facts(con)
    evaluation = evaluate(
        trials,
        tuple(spec.get("strategies", ("gpal",))),
        spec.get("candidates", {}),
        settings.get("rules", {}),  # type: ignore[arg-type]
    )
    goals = goal_table(evaluation)
    per_surface = surface_table(evaluation)
    figure = Path(out_figure)
    parts = [
        Part("h1", "Stopping without the truth"),
        Part(
            "p",
            f"Generated by `snakemake stopping` from `{database}`: {facts['trials']} trials, "
            f"GP fit mode {facts['fit_modes']}, commit {facts['commit']}, database built "
            f"{facts['date']}. No trial was rerun: every rule reads the stored traces.",
        ),
        Part("p", split_text(evaluation)),
        Part("p", GOAL_TEXT),
        Part("p", verdict(goals)),
        Part("h2", "The goal on the held-out trials"),
        Part("table", goals.drop(columns="parameters")),
        Part("h2", "Parameters chosen on the choosing half"),
        Part("table", evaluation.chosen),
        Part("h2", "Per surface and strategy (held-out seeds)"),
        Part("table", per_surface),
        Part("img", str(_relative(figure, Path(out_md).parent))),
        Part("p", TERMS_TEXT),
    ]
    write_text(out_md, markdown(parts))
    for frame, path in ((per_surface, out_csv), (evaluation.outcomes, out_trials)):
        write_csv(frame, Path(path))
    plot_lag_excess(evaluation, figure)
    return evaluation


def _relative(path: Path, base: Path) -> Path:
    """``path`` relative to ``base`` where it lies below it (figures beside the report)."""
    try:
        return path.resolve().relative_to(base.resolve())
    except ValueError:
        return path
