"""The reference run's plan, as pure functions of the config's ``reference`` section: which
traces it makes, what each script run reads, and its command-line flags. The Snakemake
rules (workflow/rules/reference.smk) hold paths and call these."""

from __future__ import annotations

from collections.abc import Mapping

from gpal.reference.scripts import LUNAR_INPUTS, SCRIPTS, SURFACE_ARGUMENT, Policy

#: The rasters a lunar run opens, besides the LAMP raster of the lunar twin's catalog entry.
ICE_RASTER = "Shoemaker_280mIceExposures.tif"


def policy_pattern(trace_pattern: str, policy: Policy) -> str:
    """A policy's trace path pattern: ``trace_pattern`` with its strategy and horizon
    filled in, surface and seed left as wildcards."""
    return trace_pattern.replace("{strategy}", policy.strategy).replace("{horizon}", policy.horizon)


def planned_traces(trace_pattern: str, reference: Mapping[str, object]) -> list[str]:
    """Every trace of the reference run: each policy of each script, surface and seed."""
    return [
        policy_pattern(trace_pattern, policy).format(surface=surface, seed=seed)
        for spec in SCRIPTS.values()
        for policy in spec.policies
        for surface in reference["surfaces"]  # type: ignore[attr-defined]
        for seed in range(int(reference["seeds"]))  # type: ignore[call-overload]
    ]


def is_lunar(surface: str) -> bool:
    return SURFACE_ARGUMENT[surface] == "Lunar"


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


def trace_flags(script: str, outputs: Mapping[str, str]) -> str:
    """`gpal reference-read` flags: where each policy's trace goes."""
    return " ".join(f"--trace {p.suffix}={outputs[p.suffix]}" for p in SCRIPTS[script].policies)


def priority(seed: int | str) -> int:
    """Seed by seed, so that an interrupted run has every script at its first seeds."""
    return 1000 - int(seed)
