"""The reference run's plan, as pure functions of the config's ``reference`` section: which
traces it makes, what each script run reads, and its command-line flags. The Snakemake
rules (workflow/rules/reference.smk) hold paths and call these.

The section names, per study of :data:`~.scripts.STUDIES` it runs, the gpal surfaces and
seeds its scripts run on and gpal's run of the same design (``gpal_configs``, results in
``gpal_results``); a study left out or set to null is not run.
"""

from __future__ import annotations

from collections.abc import Mapping

from gpal.reference.scripts import LUNAR_INPUTS, SCRIPTS, STUDIES, Policy, is_lunar

__all__ = [
    "ICE_RASTER",
    "is_lunar",
    "output_key",
    "planned_runs",
    "planned_traces",
    "policy_pattern",
    "studies",
]

#: The rasters a lunar run opens, besides the LAMP raster of the lunar twin's catalog entry.
ICE_RASTER = "Shoemaker_280mIceExposures.tif"


def studies(reference: Mapping[str, object]) -> dict[str, Mapping[str, object]]:
    """The studies the section runs, in :data:`STUDIES` order, each with its settings."""
    return {s: reference[s] for s in STUDIES if reference.get(s) is not None}  # type: ignore[misc]


def planned_runs(reference: Mapping[str, object]) -> list[tuple[str, str, int]]:
    """Every script run, as (script, surface, seed): each script of each study run, on
    each of that study's surfaces it has a twin of, for the study's seeds (its
    ``blind_seeds`` for a science-blind script, if set)."""
    runs = []
    for study, settings in studies(reference).items():
        scripts = {name: spec for name, spec in SCRIPTS.items() if spec.study == study}
        for surface in settings["surfaces"]:  # type: ignore[attr-defined]
            if not any(surface in spec.surfaces for spec in scripts.values()):
                twins = sorted({s for spec in scripts.values() for s in spec.surfaces})
                raise ValueError(
                    f"config: reference.{study}.surfaces holds {surface!r}, which no "
                    f"script of the study has a twin of: use some of {twins}"
                )
        for name, spec in scripts.items():
            seeds = int(settings["seeds"])  # type: ignore[call-overload]
            if spec.blind:
                seeds = int(settings.get("blind_seeds", seeds))  # type: ignore[attr-defined]
            runs += [
                (name, surface, seed)
                for surface in settings["surfaces"]  # type: ignore[attr-defined]
                if surface in spec.surfaces
                for seed in range(seeds)
            ]
    return runs


def policy_pattern(trace_pattern: str, policy: Policy) -> str:
    """A policy's trace path pattern: ``trace_pattern`` with its strategy and horizon
    filled in, surface and seed left as wildcards."""
    return trace_pattern.replace("{strategy}", policy.strategy).replace("{horizon}", policy.horizon)


def planned_traces(trace_pattern: str, reference: Mapping[str, object], study: str) -> list[str]:
    """Every trace of one study's reference run: each policy of each run (one trace per
    (surface, strategy, horizon, seed), whichever script makes it)."""
    traces = {
        policy_pattern(trace_pattern, policy).format(surface=surface, seed=seed)
        for name, surface, seed in planned_runs(reference)
        if SCRIPTS[name].study == study
        for policy in SCRIPTS[name].policies
    }
    return sorted(traces)


def run_flags(reference: Mapping[str, object], base_seed: int, inputs: Mapping[str, str]) -> str:
    """`gpal reference-trial` flags beyond the script and surface: the lunar rasters
    (``inputs``, role -> path, empty off the crater), the stall guard, the seed base and
    the plotting and cap options."""
    flags = [f"--input {role}={inputs[role]}" for role in LUNAR_INPUTS.values() if role in inputs]
    flags += [f"--stall-seconds {reference['stall_seconds']}", f"--base-seed {base_seed}"]
    if reference["plotting"]:
        flags.append("--plotting")
    if reference.get("max_iterations"):
        flags.append(f"--max-iterations {reference['max_iterations']}")
    return " ".join(flags)


def output_key(policy: Policy) -> str:
    """The name of a policy's trace among its read rule's outputs."""
    return f"trace_{policy.suffix}" if policy.suffix else "trace"


def trace_flags(script: str, outputs: Mapping[str, str]) -> str:
    """`gpal reference-read` flags: where each policy's trace goes."""
    return " ".join(
        f"--trace {p.suffix}={outputs[output_key(p)]}" for p in SCRIPTS[script].policies
    )


def priority(seed: int | str) -> int:
    """Seed by seed, so that an interrupted run has every script at its first seeds."""
    return 1000 - int(seed)
