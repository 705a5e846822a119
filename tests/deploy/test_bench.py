"""The latency benchmark: it runs, and its numbers are consistent."""

from __future__ import annotations

import numpy as np
import pytest

from piezotrack.deploy.bench import bench, bench_c, bench_torch, machine_info, untrained_model
from piezotrack.errors import ConfigError


def test_machine_info_names_the_cpu_and_cores():
    info = machine_info()
    assert info["cpu"] and info["cores"] >= 1
    assert {"simd", "compiler", "torch", "onnxruntime"} <= set(info)


def test_untrained_model_is_the_default_2x64_lstm():
    model = untrained_model("lstm")
    assert (model.network.layers, model.network.hidden) == (2, 64)
    assert model.spec.decimation == 10 and model.spec.n_inputs == 34


def test_torch_timing_separates_network_cycles(make_model):
    row = bench_torch(make_model("gru"), steps=30)
    assert row.network_median_us > row.other_median_us > 0
    assert row.network_p99_us >= row.network_median_us
    # amortised: about one network step per D cycles plus the cheap cycles
    assert row.per_cycle_us < row.network_median_us


@pytest.mark.cc
def test_c_timing_runs_inside_c(cc, make_model, tmp_path):
    row = bench_c(make_model("lstm"), steps=200, workdir=tmp_path)
    assert 0 < row.other_median_us < row.network_median_us <= row.network_p99_us
    # the C spreads the step over phases 0-5 of the period: the slowest cycle is one of them
    assert len(row.phase_median_us) == 4
    assert max(row.phase_median_us) <= row.network_median_us * 1.05
    assert min(row.phase_median_us[:2]) > 2 * row.other_median_us  # phases 0, 1 do work
    # amortised: about one network step per D cycles, far below a whole period's work
    assert 0 < row.per_cycle_us < sum(row.phase_median_us)
    assert "-O2" in row.note


def test_table_lists_every_row_and_the_machine(make_model, onnxruntime):
    result = bench(make_model("narx"), steps=20, c=False)
    table = result.table()
    assert [r.name for r in result.rows] == [
        "PyTorch StreamingCompensator.step",
        "ONNX Runtime session.run (network only)",
    ]
    assert table.count("\n|") == 3 and "Machine:" in table and "D = 10" in table
    assert all(np.isfinite(r.network_median_us) for r in result.rows)


def test_too_few_steps_is_an_error(make_model):
    with pytest.raises(ConfigError, match="at least 10"):
        bench(make_model("narx"), steps=3)
