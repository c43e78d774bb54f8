"""What a benchmark says of its machine: CPU model, cores, and a calibration figure."""

from __future__ import annotations

import pytest

from gpal.benchmarks.machine import calibration_seconds, describe, machine_text


def test_calibration_times_the_refit_algebra_and_restores_the_thread_count() -> None:
    import torch

    threads = torch.get_num_threads()
    small, large = calibration_seconds(n=100, repeats=3), calibration_seconds(n=400, repeats=3)
    assert 0 < small < large  # an n^3 cost: 64 times the work takes longer
    assert torch.get_num_threads() == threads


def test_a_machine_record_names_cpu_cores_and_only_with_calibrate_the_calibration() -> None:
    plain = describe()
    assert plain["cpu_model"] and plain["cores"] >= 1 and "calibration_seconds" not in plain
    text = machine_text(plain)
    assert text == f"{plain['cpu_model']}, {plain['cores']} cores"
    record = {**plain, "calibration_seconds": 0.0712, "calibration": "torch Cholesky, n = 1000"}
    assert machine_text(record).endswith("(calibration 0.0712 s: torch Cholesky, n = 1000)")


@pytest.mark.parametrize("missing", ["cpu_model", "cores"])
def test_a_machine_record_without_a_field_says_so(missing: str) -> None:
    record = {key: value for key, value in describe().items() if key != missing}
    assert ("unknown CPU" if missing == "cpu_model" else "? cores") in machine_text(record)
