"""What each of the authors' scripts runs, read from its code (docs/reference.md).

A follow-up script runs one or more policies in one process, one after another, from
the same start cell and noise. Each policy's state lives in module-level variables with
a one-letter suffix (``i_train_GP_a``, ``model_a`` ...). The seed paper's script runs
one policy, chosen by its arguments, in unsuffixed variables (``i_train_GP``,
``model``: suffix ``""``). :data:`SCRIPTS` maps the suffixes to gpal's (strategy,
horizon) of the same algorithm, and names the arguments each gpal surface corresponds
to.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

#: Unified diffs applied to a verified script before it runs (:attr:`Script.patch`).
PATCHES = Path(__file__).parent / "patches"


def variable(base: str, suffix: str) -> str:
    """A policy's variable in the script: ``base`` with its suffix (``i_train_GP_a``), or
    ``base`` alone for a script of one unsuffixed policy."""
    return f"{base}_{suffix}" if suffix else base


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
    """One of the authors' scripts as one reference job: its raw file, the policies a run
    of it makes, the study whose design it reproduces, and its command line: ``sys.argv``
    is ``[file, *surfaces[surface], *options]`` (``{seed}`` in an option is the seed)."""

    file: str
    repository: str
    policies: tuple[Policy, ...]
    study: str
    surfaces: Mapping[str, tuple[str, ...]]
    options: tuple[str, ...] = ()
    #: A patch in :data:`PATCHES` applied to the verified file before it runs (None:
    #: the file runs as it is), and why it is needed.
    patch: str | None = None
    patch_reason: str = ""
    #: Further patches for one surface (applied after ``patch``), by gpal surface.
    surface_patches: Mapping[str, str] = field(default_factory=dict)
    #: A science-blind script: it fits its GP along a fixed path (``i_train_full``, all of
    #: which it samples) on the truth ``y_true``, instead of choosing each sample.
    blind: bool = False

    def policy(self, suffix: str) -> Policy:
        return next(p for p in self.policies if p.suffix == suffix)

    def patches(self, surface: str) -> list[str]:
        """The patches a run on ``surface`` applies, in order."""
        extra = [self.surface_patches[surface]] if surface in self.surface_patches else []
        return ([self.patch] if self.patch else []) + extra

    @property
    def order_variable(self) -> str:
        """The variable holding a policy's samples in order: the cells it chose, or the
        science-blind path (of which the samples taken are the first ones)."""
        return "i_train_full" if self.blind else "i_train_GP"

    @property
    def targets_variable(self) -> str:
        """The variable holding, per cell, the values the policy's GP is trained on."""
        return "y_true" if self.blind else "y_train_full"

    def argv(self, surface: str, seed: int) -> list[str]:
        """The script's ``sys.argv`` for a run on gpal's ``surface``."""
        if surface not in self.surfaces:
            raise ValueError(
                f"surface {surface!r} has no twin in {self.file}: "
                f"use one of {sorted(self.surfaces)}"
            )
        return [self.file, *self.surfaces[surface], *(o.format(seed=seed) for o in self.options)]

    def is_lunar(self, surface: str) -> bool:
        """Whether a run on ``surface`` opens the lunar rasters (:data:`LUNAR_INPUTS`)."""
        return self.surfaces[surface][0].lower() == "lunar"


FOLLOWUP_REPOSITORY = "xfyna/Action_Cost_AL@dfe0d0a5731b5ede750d0bcf4f65e879e600ad2d"
PAPER_REPOSITORY = "xfyna/AL-BNN-GP@5e0a1b459ede6e115b4a8233b09062aa5a49a0ef"

#: The surface argument (``sys.argv[1]``) of the follow-up scripts for each gpal surface
#: of the follow-up design whose grid is the script's.
FOLLOWUP_SURFACES = {
    "parabola_uniform": ("Parabola",),
    "townsend_coarse_uniform": ("Townsend",),
    "lunar_6km_uniform": ("Lunar",),
}

#: The seed paper's active-learning script's function and noise arguments
#: (``sys.argv[1:3]``) for each gpal surface of the paper's design whose grid is the
#: script's: its Townsend grid is not the paper's (D13); its lunar crop is 3 km
#: (``r_disp = 3`` in its code), 6 km with a patch.
PAPER_SURFACES = {
    "parabola": ("parabola", "none"),
    "parabola_noisy": ("parabola", "noise"),
    "lunar_3km": ("lunar", "none"),
    "lunar_6km": ("lunar", "none"),
}

#: The seed paper's science-blind script's surfaces: its lunar crop is 6 km (``r = 6``).
BLIND_SURFACES = {
    "parabola": ("parabola", "none"),
    "parabola_noisy": ("parabola", "noise"),
    "lunar_6km": ("lunar", "none"),
}

#: Why the seed paper's scripts run patched (patches/*.diff, docs/reference.md).
PAPER_PATCH_REASON = (
    "cuts the BNN half (deepxde, 10 000 training iterations per sample, and the figure "
    "that plots it): the GP half reads none of its state"
)
BLIND_PATCH_REASON = (
    f"{PAPER_PATCH_REASON}; the GP's first training data are read from the arrays the "
    "BNN's copy was made of"
)


def _paper_script(constraint: str, local: str, horizon: str, label: str) -> Script:
    """The seed paper's active-learning script with its constraint and local flags
    (``sys.argv[6:8]``): kernel RBF; the polynomial rank and ``r_disp`` arguments are
    read by no branch a run takes. On lunar_6km a second patch sets its crop to 6 km."""
    return Script(
        "LBNN_GP_compare_activelearning.py",
        PAPER_REPOSITORY,
        (Policy("", "gpal", horizon, label),),
        study="paper",
        surfaces=PAPER_SURFACES,
        options=("RBF", "4", "3", constraint, local),
        patch="LBNN_GP_compare_activelearning.diff",
        patch_reason=PAPER_PATCH_REASON,
        surface_patches={"lunar_6km": "LBNN_GP_compare_activelearning_6km.diff"},
    )


def _blind_script(path: str, strategy: str, horizon: str) -> Script:
    """The seed paper's science-blind script on its path ``path`` (spiral or snake, the
    boustrophedon) with spacing ``horizon`` (``sys.argv[3:5]``)."""
    return Script(
        "IL_BNN_GP_compare_incremental.py",
        PAPER_REPOSITORY,
        (Policy("", strategy, horizon, f"{path} {horizon}dx"),),
        study="paper",
        surfaces=BLIND_SURFACES,
        options=(path, horizon),
        patch="IL_BNN_GP_compare_incremental.diff",
        patch_reason=BLIND_PATCH_REASON,
        blind=True,
    )


#: The follow-up's three scripts and the seed paper's GP script under its three GPAL
#: flag settings. The constrained script's horizons k dx are disks of radius sqrt(k) dx
#: (D15); the normalized script's "Local" is the 8-neighbourhood horizon (its 1 dx
#: policy) and its "NN" a one-step move toward the global argmax (the seed paper's GPAL
#: global, gpal's ``gpal`` at horizon global). The seed paper's NN and local are one
#: code path (D7: a 3 sqrt(3) dx disk); its global moves one step toward the global
#: argmax (constraint flag 1; flag 0 is the unconstrained branch of D8, not in the paper).
#: The seed paper's science-blind script follows its spiral or snake path at a spacing.
SCRIPTS: dict[str, Script] = {
    "conventional": Script(
        "conventional_unconstrained_AL.py",
        FOLLOWUP_REPOSITORY,
        (Policy("a", "gpal_jump", "global", "Conventional"),),
        study="followup",
        surfaces=FOLLOWUP_SURFACES,
        options=("seed{seed}",),
    ),
    "constrained": Script(
        "distance-constrained_AL.py",
        FOLLOWUP_REPOSITORY,
        tuple(
            Policy(suffix, "gpal_jump", horizon, f"{horizon}dx")
            for suffix, horizon in zip("alnsp", ("2", "3", "5", "7", "10"), strict=True)
        ),
        study="followup",
        surfaces=FOLLOWUP_SURFACES,
        options=("seed{seed}",),
    ),
    "normalized": Script(
        "distance-normalized_AL.py",
        FOLLOWUP_REPOSITORY,
        (
            Policy("a", "gpal_norm", "global", "Autoscale"),
            Policy("l", "gpal_jump", "1", "Local"),
            Policy("n", "gpal", "global", "NN"),
        ),
        study="followup",
        surfaces=FOLLOWUP_SURFACES,
        options=("seed{seed}",),
    ),
    "al_nn": _paper_script("1", "2", "1", "GPAL NN"),
    "al_local": _paper_script("1", "1", "3", "GPAL local"),
    "al_global": _paper_script("1", "0", "global", "GPAL global"),
    **{f"il_spiral_{h}": _blind_script("spiral", "spiral", h) for h in ("1", "2", "4")},
    **{f"il_snake_{h}": _blind_script("snake", "boustrophedon", h) for h in ("1", "2", "5", "10")},
}

#: The studies whose designs the scripts reproduce, in the config's ``reference`` order.
STUDIES = ("followup", "paper")

#: The rasters a lunar run opens from its working folder, by the name it opens them
#: with, and the pipeline file each is (the 5 m DEM is a stand-in, :mod:`.standin`).
LUNAR_INPUTS = {
    "Shoemaker_250mLAMP-OnOffRatio.tif": "lamp",
    "Shoemaker_280mIceExposures.tif": "ice",
    "Shoemaker_5mDEM.tif": "dem",
}


def study_scripts(study: str) -> dict[str, Script]:
    """The scripts of one study, by name."""
    return {name: spec for name, spec in SCRIPTS.items() if spec.study == study}


def surface_names() -> list[str]:
    """Every gpal surface some script has a twin of."""
    return sorted({surface for spec in SCRIPTS.values() for surface in spec.surfaces})


def is_lunar(surface: str) -> bool:
    """Whether a script's run on ``surface`` opens the lunar rasters."""
    return any(spec.is_lunar(surface) for spec in SCRIPTS.values() if surface in spec.surfaces)


def script(name: str) -> Script:
    if name not in SCRIPTS:
        raise ValueError(f"unknown reference script {name!r}: use one of {sorted(SCRIPTS)}")
    return SCRIPTS[name]
