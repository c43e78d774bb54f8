"""What each of the authors' scripts runs, read from its code (docs/reference.md).

A script runs one or more policies in one process, one after another, from the same
start cell and noise. Each policy's state lives in module-level variables with a
one-letter suffix (``i_train_GP_a``, ``model_a`` ...); :data:`SCRIPTS` maps the
suffixes to gpal's (strategy, horizon) of the same algorithm, and names the surface
argument each gpal surface corresponds to.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Policy:
    """One policy of a script: its variable suffix and gpal's name for what it does."""

    suffix: str
    strategy: str
    horizon: str
    #: The script's own label (its plot legend or comment).
    label: str


@dataclass(frozen=True)
class Script:
    """One of the authors' scripts: its raw file name and the policies it runs."""

    file: str
    repository: str
    policies: tuple[Policy, ...]

    def policy(self, suffix: str) -> Policy:
        return next(p for p in self.policies if p.suffix == suffix)


FOLLOWUP_REPOSITORY = "xfyna/Action_Cost_AL@dfe0d0a5731b5ede750d0bcf4f65e879e600ad2d"

#: The follow-up's three scripts. The constrained script's horizons k dx are disks of
#: radius sqrt(k) dx (D15); the normalized script's "Local" is the 8-neighbourhood
#: horizon (its 1 dx policy) and its "NN" a one-step move toward the global argmax
#: (the seed paper's GPAL global, gpal's ``gpal`` at horizon global).
SCRIPTS: dict[str, Script] = {
    "conventional": Script(
        "conventional_unconstrained_AL.py",
        FOLLOWUP_REPOSITORY,
        (Policy("a", "gpal_jump", "global", "Conventional"),),
    ),
    "constrained": Script(
        "distance-constrained_AL.py",
        FOLLOWUP_REPOSITORY,
        tuple(
            Policy(suffix, "gpal_jump", horizon, f"{horizon}dx")
            for suffix, horizon in zip("alnsp", ("2", "3", "5", "7", "10"), strict=True)
        ),
    ),
    "normalized": Script(
        "distance-normalized_AL.py",
        FOLLOWUP_REPOSITORY,
        (
            Policy("a", "gpal_norm", "global", "Autoscale"),
            Policy("l", "gpal_jump", "1", "Local"),
            Policy("n", "gpal", "global", "NN"),
        ),
    ),
}

#: The surface argument (``sys.argv[1]``) of the follow-up scripts for each gpal surface
#: of the follow-up design whose grid is the script's.
SURFACE_ARGUMENT = {
    "parabola_uniform": "Parabola",
    "townsend_coarse_uniform": "Townsend",
    "lunar_6km_uniform": "Lunar",
}

#: The rasters a lunar run opens from its working folder, by the name it opens them
#: with, and the pipeline file each is (the 5 m DEM is a stand-in, :mod:`.standin`).
LUNAR_INPUTS = {
    "Shoemaker_250mLAMP-OnOffRatio.tif": "lamp",
    "Shoemaker_280mIceExposures.tif": "ice",
    "Shoemaker_5mDEM.tif": "dem",
}


def script(name: str) -> Script:
    if name not in SCRIPTS:
        raise ValueError(f"unknown reference script {name!r}: use one of {sorted(SCRIPTS)}")
    return SCRIPTS[name]
