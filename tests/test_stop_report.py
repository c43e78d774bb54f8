"""`gpal stopping` on a database: the report, its tables and figure, a database mixing
trace schema versions, and its one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import yaml
from test_storage import older_trace
from workflow_runs import REPO, gpal_in_process

from gpal.database.build import build_database

OUTPUTS = ("stopping.md", "stopping.csv", "stopping_trials.csv", "stopping.png")


def stopping_section() -> dict:
    return yaml.safe_load((REPO / "workflow" / "config.yaml").read_text())["stopping"]


def test_a_database_of_old_and_new_traces_is_evaluated(good_trace: Path, tmp_path: Path) -> None:
    old = older_trace(good_trace, tmp_path / "traces" / "v1.parquet", seed=99)
    database = tmp_path / "mixed.duckdb"
    build_database([good_trace, old], [tmp_path / "surfaces" / "tiny.parquet"], database)
    out = [tmp_path / "out" / name for name in OUTPUTS]
    done = gpal_in_process(
        "stopping", "--database", str(database), "--settings-json",
        json.dumps(stopping_section()), "--out", str(out[0]), "--csv", str(out[1]),
        "--trials-csv", str(out[2]), "--figure", str(out[3]), cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert all(path.stat().st_size > 0 for path in out)
    trials = pd.read_csv(out[2])
    needs_new = trials[trials.rule.isin(["mean_change", "all_of"])].set_index("seed").evaluable
    assert not needs_new.loc[99].any() and needs_new.loc[3].all()
    assert trials[trials.rule == "loo_settle"].evaluable.all()  # LOO was always recorded
    text = out[0].read_text()
    assert "Held-out split" in text and "seeds [3]" in text and "seeds [99]" in text
    assert "stopping.png" in text


def test_bad_settings_are_one_line_errors_and_nothing_is_written(tmp_path: Path) -> None:
    cases = {
        '{"stop": null}': "'rules' is a required property",
        "{not json": "not valid JSON",
        json.dumps({**stopping_section(), "rules": {"mean_change": {"threshold": -1}}}):
            "rules.mean_change.threshold",
    }  # fmt: skip
    for settings, needle in cases.items():
        done = gpal_in_process("stopping", "--database", str(tmp_path / "none.duckdb"),
                        "--settings-json", settings, "--out", str(tmp_path / "o" / "s.md"),
                        cwd=tmp_path)  # fmt: skip
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(lines) == 1 and needle in lines[0], done.stderr
    done = gpal_in_process("stopping", "--database", str(tmp_path / "none.duckdb"),
                    "--settings-json", json.dumps(stopping_section()),
                    "--out", str(tmp_path / "o" / "s.md"), cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2 and "does not exist" in done.stderr
    assert not (tmp_path / "o").exists()
