"""The reference implementation: the harness that runs the authors' scripts unchanged
(statement by statement, seeded, its models observed, a stalled policy ended), the run
record, the reader into gpal traces, the stand-in DEM, and one short pipeline run of the
real scripts from the shared mirror."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from gpal.data.grid import Grid
from gpal.data.surfaces import Surface
from gpal.reference.harness import load_run, run_script, save_run, statement_policy
from gpal.reference.reader import ReferenceReadError, cell_map, policy_trace, reference_traces
from gpal.reference.scripts import Policy, Script
from gpal.reference.standin import FACTOR, NODATA, standin_values

#: A script shaped like the authors': module-level state with one-letter suffixes, a GP
#: per sample, and policy a's loop spinning forever once no cell is left (their D6).
FAKE_SCRIPT = """
import random
import gpytorch
import numpy as np
import torch

x_true = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
y_true = x_true[:, 0] + 2 * x_true[:, 1]
y_obs = y_true + np.random.rand(4) * 0.1
y_train_full_a = y_true
y_train_full_b = y_obs


class Model(gpytorch.models.ExactGP):
    def __init__(self, x, y, likelihood):
        super().__init__(x, y, likelihood)
        self.mean_module = gpytorch.means.ConstantMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(ard_num_dims=2))

    def forward(self, x):
        return gpytorch.distributions.MultivariateNormal(
            self.mean_module(x), self.covar_module(x))


def fit(cells, targets):
    likelihood = gpytorch.likelihoods.GaussianLikelihood()
    x = torch.from_numpy(x_true[cells]).float()
    return likelihood, Model(x, torch.from_numpy(targets[cells]).float(), likelihood)


sample_iter = 4
i_train_GP_a = [random.randrange(4)]
y_RMS_GP_a = []
likelihood_a, model_a = fit(i_train_GP_a, y_train_full_a)
for i_train_a in range(sample_iter):
    likelihood_a, model_a = fit(i_train_GP_a, y_train_full_a)
    y_RMS_GP_a.append(0.5)
    free = [c for c in range(4) if c not in i_train_GP_a]
    while not free:
        pass
    i_train_GP_a.append(free[0])
i_train_GP_b = [0]
for i_train_b in range(2):
    likelihood_b, model_b = fit(i_train_GP_b, y_train_full_b)
    i_train_GP_b.append(i_train_b + 1)
"""

FAKE = Script(
    "fake.py",
    "nobody/nothing@0",
    (Policy("a", "gpal_jump", "global", "A"), Policy("b", "gpal_jump", "1", "B")),
    study="followup",
    surfaces={"square": ("Square",)},
)


@pytest.fixture(scope="module")
def fake_run(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("fake")
    script = folder / "fake.py"
    script.write_text(FAKE_SCRIPT)
    (folder / "run").mkdir()
    return run_script(script, ["fake.py"], folder / "run", ["a", "b"], seed=5, stall_seconds=1.0)


def square_surface(truth: np.ndarray, name: str = "square") -> Surface:
    return Surface(name, Grid(np.array([0.0, 1.0]), np.array([0.0, 1.0])), truth)


def test_statements_are_assigned_to_policies_by_the_scripts_variable_names() -> None:
    body = ast.parse(
        "for i_train_a in range(3): pass\n"
        "likelihood_l, model_l, optimizer_l = GPtrain(x, y, 100)\n"
        "for i in range(10): pass\n"
        "model_q = 1\n"
        "y_true = y_obs\n"
    ).body
    assert [statement_policy(node, ["a", "l"]) for node in body] == ["a", "l", None, None, None]


def test_a_script_of_one_unsuffixed_policy_is_recognised_by_its_plain_names() -> None:
    body = ast.parse(
        "i_train = []\n"
        "likelihood, model, optimizer, output, loss = GPtrain(X_train_GP, y_train_GP, 100)\n"
        "BNN_model = dde.Model(data, net)\n"
        "for i_train in range(sample_iter): pass\n"
        "for i in range(10): pass\n"
    ).body
    assert [statement_policy(node, [""]) for node in body] == [None, "", None, "", None]


#: The seed paper's verified script in the shared mirror (tests run offline from it).
PAPER_SCRIPT = Path(__file__).resolve().parents[2] / "shared" / "reference" / "al_bnn_gp"


def test_the_seed_papers_script_runs_patched_without_its_bnn_half(tmp_path: Path) -> None:
    """The patch applies to the pinned file exactly, and what it leaves parses and holds
    no BNN training; a file that is not the pinned one is refused with one line."""
    from gpal.reference.harness import ReferenceRunError, apply_patch
    from gpal.reference.scripts import PATCHES, script

    spec = script("al_global")
    original = PAPER_SCRIPT / spec.file
    patched = apply_patch(original, PATCHES / spec.patch, tmp_path)
    source = patched.read_text()
    ast.parse(source)
    assert "import deepxde" in original.read_text() and "import deepxde" not in source
    start, end = "for i_train in range(sample_iter):", "#%% plot performance"
    loop = source[source.index(start) : source.index(end)]
    assert "BNN_model.train" not in loop and "plotBoth()" not in loop
    assert "likelihood, model, optimizer, output, loss = GPtrain" in loop  # the GP half stays
    changed = tmp_path / "changed" / spec.file
    changed.parent.mkdir()
    text = original.read_bytes()
    changed.write_bytes(text.replace(b"training_iter = 100", b"training_iter = 50"))
    with pytest.raises(ReferenceRunError, match="does not apply") as failure:
        apply_patch(changed, PATCHES / spec.patch, tmp_path / "changed")
    assert "\n" not in str(failure.value)


def test_the_seed_papers_science_blind_script_runs_patched_along_its_path(
    tmp_path: Path,
) -> None:
    """The real science-blind script, its BNN half cut and its path capped to 10 + 2
    samples: its trace follows its spiral (not the cells 10, 11, 12 it measures distance
    along, D11), every sample from the 10th on has a model, and it ends with path_end."""
    from gpal.cli import main
    from gpal.data.surfaces import build_surface, load_catalog
    from gpal.traces.storage import read_trace, write_surface

    surface = build_surface(load_catalog()["parabola"])
    write_surface(surface, tmp_path / "parabola.parquet")
    record, trace = tmp_path / "run.npz", tmp_path / "trace.parquet"
    common = ["--surface-file", str(tmp_path / "parabola.parquet"), "--record", str(record)]
    script = str(PAPER_SCRIPT / "IL_BNN_GP_compare_incremental.py")
    main(["reference-trial", "--script", "il_spiral_2", "--seed", "0", "--max-iterations", "2",
          "--script-file", script, *common])  # fmt: skip
    main(["reference-read", "--record", str(record), "--trace", f"={trace}",
          "--surface-file", str(tmp_path / "parabola.parquet")])  # fmt: skip
    frame = read_trace(trace)
    assert len(frame) == 12 and frame.cell.iloc[0] == surface.grid.index(10, 10)  # centre
    assert frame.distance.iloc[1:].between(0.1, 0.21).all()  # spiral steps, not raster jumps
    assert frame.rmse_true.notna().tolist() == [False] * 9 + [True] * 3
    assert frame.stop_reason.iloc[-1] == "path_end"
    assert np.allclose(frame.y_obs, frame.y_true)  # trained on the truth (D2)


def test_each_script_gets_its_own_command_line_for_a_gpal_surface() -> None:
    from gpal.reference.scripts import is_lunar, script

    assert script("constrained").argv("lunar_6km_uniform", 3) == [
        "distance-constrained_AL.py", "Lunar", "seed3"
    ]  # fmt: skip
    assert script("al_nn").argv("parabola_noisy", 0) == [
        "LBNN_GP_compare_activelearning.py", "parabola", "noise", "RBF", "4", "3", "1", "2"
    ]  # fmt: skip
    assert script("al_global").argv("lunar_3km", 0)[-2:] == ["1", "0"]
    assert is_lunar("lunar_3km") and is_lunar("lunar_6km_uniform") and not is_lunar("parabola")
    with pytest.raises(ValueError, match="no twin"):
        script("al_nn").argv("townsend", 0)


def test_the_plan_runs_each_study_s_scripts_on_its_own_surfaces_and_seeds() -> None:
    from gpal.reference.plan import planned_runs, planned_traces

    reference = {
        "followup": {"surfaces": ["parabola_uniform"], "seeds": 1},
        "paper": {"surfaces": ["parabola", "lunar_3km"], "seeds": 2, "blind_seeds": 1},
    }
    runs = planned_runs(reference)
    assert ("conventional", "parabola_uniform", 0) in runs
    assert ("al_local", "lunar_3km", 1) in runs
    # the science-blind script: its own seeds, and no lunar_3km (it crops 6 km only)
    assert ("il_snake_5", "parabola", 0) in runs and ("il_snake_5", "parabola", 1) not in runs
    assert not any(name.startswith("il_") and surface == "lunar_3km" for name, surface, _ in runs)
    assert len(runs) == 3 + 3 * 2 * 2 + 7 * 1
    paper = planned_traces("{surface}/{strategy}/{horizon}/{seed}", reference, "paper")
    assert "parabola/gpal/3/1" in paper and "parabola/spiral/4/0" in paper
    assert len(paper) == 3 * 2 * 2 + 7
    assert len(planned_runs({"followup": None, "paper": reference["paper"]})) == 12 + 7
    with pytest.raises(ValueError, match=r"reference\.paper\.surfaces holds 'townsend'"):
        planned_runs({"paper": {"surfaces": ["townsend"], "seeds": 1}})


def test_a_stalled_policy_ends_as_a_stall_and_the_scripts_next_policy_still_runs(fake_run) -> None:
    a, b = fake_run.policies["a"], fake_run.policies["b"]
    assert a.end == "stall" and len(a.order) == 4 and sorted(a.order) == [0, 1, 2, 3]
    assert b.end == "budget" and b.order == [0, 1, 2]
    assert a.script_rmse == [0.5] * 4


#: Policy a fails after its first model, before its loop; policy b runs as planned.
FAILING_SCRIPT = (
    FAKE_SCRIPT.split("sample_iter = 4")[0]
    + """
sample_iter = 2
i_train_GP_a = [0]
likelihood_a, model_a = fit(i_train_GP_a, y_train_full_a)
y_RMS_GP_a = [1.0 / len([])]
for i_train_a in range(sample_iter):
    i_train_GP_a.append(i_train_a + 1)
    likelihood_a, model_a = fit(i_train_GP_a, y_train_full_a)
i_train_GP_b = [0]
for i_train_b in range(2):
    likelihood_b, model_b = fit(i_train_GP_b, y_train_full_b)
    i_train_GP_b.append(i_train_b + 1)
"""
)


def test_a_policy_that_fails_after_its_first_model_stops_there(tmp_path: Path) -> None:
    """The failure ends the policy as an error (its loop does not run on the broken
    state, as the script would not have gone on) and the next policy still runs."""
    script = tmp_path / "failing.py"
    script.write_text(FAILING_SCRIPT)
    (tmp_path / "run").mkdir()
    run = run_script(script, ["failing.py"], tmp_path / "run", ["a", "b"], seed=1)
    a, b = run.policies["a"], run.policies["b"]
    assert a.end.startswith("error: ZeroDivisionError") and a.order == [0]
    assert [(m.policy, m.n_train) for m in run.models] == [("a", 1), ("b", 1), ("b", 2)]
    assert b.end == "budget" and b.order == [0, 1, 2]


def test_every_model_is_seen_with_its_training_size_and_evaluated_on_every_cell(
    fake_run,
) -> None:
    sizes = [(m.policy, m.n_train) for m in fake_run.models]
    assert sizes == [("a", 1), ("a", 1), ("a", 2), ("a", 3), ("a", 4), ("b", 1), ("b", 2)]
    assert all(m.mean.shape == (4,) and m.variance.shape == (4,) for m in fake_run.models)
    assert set(fake_run.models[-1].hyper) == {
        "constant", "noise", "outputscale", "lengthscale1", "lengthscale2"
    }  # fmt: skip
    np.testing.assert_array_equal(fake_run.truth, [0.0, 2.0, 1.0, 3.0])


def test_the_seed_fixes_what_the_script_draws(tmp_path: Path, fake_run) -> None:
    script = tmp_path / "fake.py"
    script.write_text(FAKE_SCRIPT)
    (tmp_path / "run").mkdir()
    again = run_script(script, ["fake.py"], tmp_path / "run", ["a", "b"], seed=5, stall_seconds=1)
    assert again.policies["a"].order == fake_run.policies["a"].order
    np.testing.assert_array_equal(again.observed, fake_run.observed)
    np.testing.assert_array_equal(again.models[-1].mean, fake_run.models[-1].mean)


def test_a_run_record_reads_back_as_it_was_written(tmp_path: Path, fake_run) -> None:
    save_run(fake_run, tmp_path / "run.npz", {"script": "fake", "seed": 2})
    back, about = load_run(tmp_path / "run.npz")
    assert about == {"script": "fake", "seed": 2}
    assert back.policies["a"].order == fake_run.policies["a"].order
    assert back.policies["a"].end == "stall"
    np.testing.assert_array_equal(back.policies["b"].targets, fake_run.policies["b"].targets)
    for ours, theirs in zip(back.models, fake_run.models, strict=True):
        assert (ours.policy, ours.n_train, ours.hyper) == (
            theirs.policy,
            theirs.n_train,
            theirs.hyper,
        )
        np.testing.assert_array_equal(ours.mean, theirs.mean)


def test_a_policy_becomes_a_gpal_trace_by_gpals_definitions(fake_run) -> None:
    surface = square_surface(np.array([0.0, 2.0, 1.0, 3.0]))
    cells = cell_map(fake_run, surface)
    np.testing.assert_array_equal(cells, [0, 1, 2, 3])
    trace = policy_trace(fake_run, FAKE.policy("a"), surface, 7, cells)
    order = fake_run.policies["a"].order
    assert trace.cell.tolist() == order and (trace.seed == 7).all()
    steps = np.hypot(*np.diff(surface.grid.coords[order], axis=0).T)
    np.testing.assert_allclose(trace.distance_cum, np.concatenate([[0.0], np.cumsum(steps)]))
    last = fake_run.models[4]  # the model on all 4 samples (the stall came after it)
    assert trace.rmse_true.iloc[3] == pytest.approx(
        np.sqrt(np.mean((last.mean - surface.truth) ** 2))
    )
    assert trace.phase.tolist() == ["init", "explore", "explore", "explore"]
    assert trace.stop_reason.iloc[-1] == "stall"
    assert trace.loo_rmse.isna().all()  # a signal the scripts do not compute


def test_a_script_run_on_another_grid_or_field_is_refused(fake_run) -> None:
    with pytest.raises(ReferenceReadError, match="truth differs"):
        cell_map(fake_run, square_surface(np.array([0.0, 2.0, 1.0, 3.5])))
    wide = Surface("wide", Grid(np.array([0.0, 2.0]), np.array([0.0, 2.0])), np.zeros(4))
    with pytest.raises(ReferenceReadError, match="not gpal's grid"):
        cell_map(fake_run, wide)


def test_an_authors_trace_passes_the_trace_checks_and_enters_the_database_as_authors(
    tmp_path: Path, fake_run
) -> None:
    from gpal.database.build import build_database
    from gpal.traces.checks import trace_problem
    from gpal.traces.storage import write_surface, write_trace

    surface = square_surface(np.array([0.0, 2.0, 1.0, 3.0]))
    write_surface(surface, tmp_path / "square.parquet")
    about = {"script": "fake", "seed": 0, "base_seed": 0}
    paths = []
    for suffix, (trace, config) in reference_traces(fake_run, about, FAKE, surface).items():
        path = tmp_path / f"{suffix}.parquet"
        write_trace(trace, path, config)
        assert trace_problem(path) is None
        paths.append(path)
    build_database(paths, [tmp_path / "square.parquet"], tmp_path / "db.duckdb")
    import duckdb

    with duckdb.connect(str(tmp_path / "db.duckdb"), read_only=True) as con:
        rows = con.execute(
            "SELECT implementation, horizon, budget FROM trials ORDER BY 2"
        ).fetchall()
    assert rows == [("authors", "1", 1 + 4), ("authors", "global", 1 + 4)]


def test_the_standin_dem_holds_the_elevation_where_the_scripts_read_it() -> None:
    elevation = np.array([[10.25, np.nan], [-3.0, 7.0]])
    values = standin_values(elevation)
    assert values.shape == (2 * FACTOR, 2 * FACTOR) and values.dtype == np.int16
    np.testing.assert_array_equal(values[::FACTOR, ::FACTOR], [[20, NODATA], [-6, 14]])
    assert (values[1::FACTOR] == NODATA).all()


@pytest.mark.pipeline
def test_the_reference_target_runs_the_real_scripts_offline(tmp_path: Path) -> None:
    """`snakemake reference` on one surface and seed per study, three samples per policy,
    from the shared mirror: every policy of every script becomes an authors' trace in its
    study's database, and both reports gain the authors' column."""
    from workflow_runs import REPO, copy_workflow, run_gpal, snakemake

    workdir = copy_workflow(tmp_path / "reference")
    snakemake(
        workdir, "-j2", "reference", configfile="tests/config/reference_tiny.yaml",
        mirror=REPO.parent / "shared",
    )  # fmt: skip
    out = run_gpal(
        "query", "--database", "results/reference_tiny/reference/gpal.duckdb", "--format", "csv",
        "SELECT implementation, count(*) AS n FROM trials GROUP BY 1", cwd=workdir,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.replace('"', "").split() == ["implementation,n", "authors,9"]
    import pandas as pd

    findings = pd.read_csv(workdir / "results/reference_tiny/reference/followup.csv")
    assert (findings.authors != "not run").any()  # the same checks on the scripts' trials
    report = (workdir / "results/reference_tiny/reference/followup.md").read_text()
    assert "gpal and the authors' scripts: parabola_uniform" in report
    assert "Speed: CPU seconds per sample" in report
    out = run_gpal(
        "query", "--database", "results/reference_tiny/reference/paper.duckdb", "--format",
        "csv", "SELECT strategy, horizon, implementation FROM trials ORDER BY 2", cwd=workdir,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.replace('"', "").split()[1:] == [
        "gpal,1,authors", "gpal,3,authors", "gpal,global,authors"
    ]  # fmt: skip
    out = run_gpal(
        "query", "--database", "results/reference_tiny/reference/combined.duckdb", "--format",
        "csv", "SELECT implementation, count(*) AS n FROM trials GROUP BY 1 ORDER BY 1",
        cwd=workdir,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.replace('"', "").split() == ["implementation,n", "authors,12", "gpal,7"]
    claims = pd.read_csv(workdir / "results/reference_tiny/reference/reproduction.csv")
    assert (claims.authors != "not run").any() and (claims.authors == "not run").any()
    paper = (workdir / "results/reference_tiny/reference/reproduction.md").read_text()
    assert "gpal and the authors' scripts: parabola" in paper
    assert "The authors' own scripts, run here (3 trials)" in paper


#: A real run of the conventional script (parabola, seed 0, its loop cut to 4 iterations)
#: as `gpal reference-trial` saved it: the reader is tested on the scripts' own output.
SAVED_RUN = Path(__file__).parent / "data" / "reference_conventional_parabola_uniform_seed0.npz"


def test_the_reader_turns_a_saved_run_of_the_real_script_into_a_gpal_trace() -> None:
    from gpal.data.surfaces import build_surface, load_catalog
    from gpal.reference.scripts import script

    run, about = load_run(SAVED_RUN)
    assert about["script"] == "conventional" and about["max_iterations"] == 4
    surface = build_surface(load_catalog()["parabola_uniform"])
    traces = reference_traces(run, about, script("conventional"), surface)
    trace, config = traces["a"]
    n0 = config["n0"]
    assert len(trace) == n0 + 4 and config["budget_samples"] == n0 + 4
    assert trace.phase.tolist() == ["init"] * n0 + ["explore"] * 4
    assert trace.cell.is_unique and trace.stop_reason.iloc[-1] == "budget"
    # the script trains this policy on the noiseless truth (D2): y_obs is what it learned
    assert np.allclose(trace.y_obs, trace.y_true)
    modelled = trace.dropna(subset=["rmse_true"])
    assert modelled.step.tolist() == list(range(n0 - 1, n0 + 3))  # none on the last sample
    last = [m for m in run.models if m.n_train == n0 + 3][-1]
    cells = cell_map(run, surface)
    ours = np.empty(surface.size)
    ours[cells] = last.mean
    expected = np.sqrt(np.mean((ours - surface.truth) ** 2))
    assert modelled.rmse_true.iloc[-1] == pytest.approx(expected, rel=1e-12)
