"""Benchmark bookkeeping: stage statistics, achieved GFLOP/s, the peak micro-benchmark,
the preprocessing it times, and the CLI's compute report."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from bislim6d.runtime.benchmark import NOTABLE_ISA, machine_info, peak_gflops, summarize
from bislim6d.runtime.cli import cli
from bislim6d.runtime.letterbox import Letterbox, input_tensor

from .helpers import constant_model, make_spec


def test_summary_and_achieved_gflops_by_hand():
    timings = [{"preprocess": 1.0, "inference": ms} for ms in (10.0, 20.0, 30.0, 40.0, 50.0)]
    result = summarize(timings, {})
    assert result.stages["inference"]["median"] == 30.0
    assert result.stages["total"]["median"] == 31.0
    assert result.fps == pytest.approx(1000 / 31.0)
    assert result.achieved_gflops is None and result.peak_fraction is None
    result.gflops, result.peak_gflops = 3.0, 200.0
    assert result.achieved_gflops == pytest.approx(100.0)  # 3 GFLOPs in 30 ms
    assert result.peak_fraction == pytest.approx(0.5)
    assert result.to_json()["compute"]["peak_fraction"] == pytest.approx(0.5)
    assert "50% of peak" in result.table()


@pytest.mark.parametrize("int8", [False, True])
def test_peak_micro_benchmark_runs(int8):
    assert 1.0 < peak_gflops(threads=1, int8=int8, runs=1) < 1e5


def test_input_tensor_is_rgb_chw_over_255():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (48, 64, 3), np.uint8)
    canvas = Letterbox.fit(image.shape[:2], (64, 96)).apply(image)
    expected = canvas[:, :, ::-1].transpose(2, 0, 1)[None].astype(np.float32)
    expected *= np.float32(1.0 / 255.0)
    tensor = input_tensor(canvas)
    assert tensor.shape == (1, 3, 64, 96) and tensor.dtype == np.float32
    np.testing.assert_array_equal(tensor, expected)


def quick_benchmark_args(tmp_path) -> list[str]:
    """``bislim6d benchmark`` of a small constant model, 3 runs on one thread."""
    spec = make_spec(2, input_size=(64, 64))
    model = constant_model(tmp_path / "m.onnx", spec, np.zeros((spec.num_predictors, 21)))
    return ["benchmark", str(model), "--runs", "3", "--warmup", "1", "--threads", "1"]


def test_cli_reports_compute_against_the_peak(tmp_path):
    args = quick_benchmark_args(tmp_path)
    result = CliRunner().invoke(cli, [*args, "--gflops", "2.5", "--peak", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    compute = report["compute"]
    seconds = report["stages_ms"]["inference"]["median"] / 1e3
    assert compute["achieved_gflops_per_s"] == pytest.approx(2.5 / seconds)
    assert compute["peak_fraction"] == pytest.approx(
        compute["achieved_gflops_per_s"] / compute["peak_gflops_per_s"]
    )
    assert report["machine"]["cores"] >= 1 and report["machine"]["onnxruntime"]
    assert "of peak" in CliRunner().invoke(cli, [*args, "--gflops", "2.5", "--peak"]).output


def test_machine_info_names_cpu_and_versions():
    info = machine_info()
    assert info["cpu"] and info["cores"] >= 1 and info["date"].startswith("20")
    assert set(info["isa"]) <= set(NOTABLE_ISA)


def test_cli_with_tta_counts_every_pass_of_the_network(tmp_path):
    args = quick_benchmark_args(tmp_path)
    result = CliRunner().invoke(cli, [*args, "--gflops", "2.5", "--tta", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["settings"]["passes"] == 3 and report["compute"]["gflops"] == 7.5
    assert "3 passes per image" in CliRunner().invoke(cli, [*args, "--tta"]).output


def test_cli_records_the_threshold_it_ran_at_the_models_own(tmp_path):
    spec = make_spec(2, input_size=(64, 64))
    spec.conf_threshold = 0.45
    model = constant_model(tmp_path / "m.onnx", spec, np.zeros((spec.num_predictors, 21)))
    args = ["benchmark", str(model), "--runs", "2", "--warmup", "0", "--threads", "1", "--json"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["settings"]["conf"] == 0.45
