"""One database of two implementations: gpal's trials and the authors' scripts' on the
same keys, stacked with their implementation; what cannot be told apart is refused."""

from __future__ import annotations

from pathlib import Path

import duckdb
import pytest

from gpal.database.build import build_database
from gpal.database.combine import combine_databases
from gpal.database.read import DatabaseError
from gpal.traces.storage import write_surface, write_trace
from gpal.trial.simulate import TrialConfig, run_trial


def _database(root: Path, surface, implementation: str, seeds: tuple[int, ...]) -> Path:
    """Short gpal_jump trials on ``surface``, their traces marked ``implementation``."""
    from conftest import CHEAP_FIT

    root.mkdir()
    write_surface(surface, root / "tiny.parquet")
    traces = []
    for seed in seeds:
        config = TrialConfig("tiny", "gpal_jump", "2", seed=seed, n0=3, budget_samples=12,
                             fit=CHEAP_FIT)  # fmt: skip
        settings = {**config.as_dict(), "surface_info": surface.describe()}
        path = root / f"seed={seed}.parquet"
        write_trace(
            run_trial(surface, config), path, {**settings, "implementation": implementation}
        )
        traces.append(path)
    build_database(traces, [root / "tiny.parquet"], root / "gpal.duckdb", min_settled=3)
    return root / "gpal.duckdb"


@pytest.fixture(scope="module")
def databases(tmp_path_factory: pytest.TempPathFactory, make_surface) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("combine")
    surface = make_surface(6)
    return (
        _database(root / "gpal", surface, "gpal", (0, 1)),
        _database(root / "authors", surface, "authors", (0,)),
    )


def test_trials_of_both_implementations_share_one_database(tmp_path: Path, databases) -> None:
    out = tmp_path / "combined.duckdb"
    counts = combine_databases(list(databases), out)
    assert counts["trials"] == 3 and counts["surfaces"] == 1  # shared facts kept once
    with duckdb.connect(str(out), read_only=True) as con:
        per = con.execute(
            "SELECT implementation, count(*) FROM trials GROUP BY 1 ORDER BY 1"
        ).fetchall()
        steps = con.execute(
            "SELECT implementation, count(*) FROM traces GROUP BY 1 ORDER BY 1"
        ).fetchall()
        summary = con.execute("SELECT implementation, trials FROM summary ORDER BY 1").fetchall()
        views = con.execute("SELECT count(*) FROM duckdb_views() WHERE NOT internal").fetchone()
    assert per == [("authors", 1), ("gpal", 2)]
    assert steps == [("authors", 12), ("gpal", 24)]
    assert summary == [("authors", 1), ("gpal", 2)]
    assert views == (0,)  # every table and view is stored; none reads the sources' files


def test_the_same_trial_twice_under_one_implementation_is_refused(
    tmp_path: Path, databases
) -> None:
    out = tmp_path / "combined.duckdb"
    with pytest.raises(DatabaseError, match="more than one database") as failure:
        combine_databases([databases[0], databases[0]], out)
    assert "\n" not in str(failure.value)
    assert not out.exists() and list(tmp_path.iterdir()) == []  # nothing written
    with pytest.raises(DatabaseError, match="does not exist"):
        combine_databases([databases[0], tmp_path / "missing.duckdb"], out)
