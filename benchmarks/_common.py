"""What the benchmark scripts share: where the repository and the shared data are, and
how results are written (``benchmarks/results/NAME.{json,md}``)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import EvaluationReport, Targets, evaluate, read_targets
from bislim6d.runtime.image import read_image
from bislim6d.runtime.results import write_text_atomic

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BISLIM6D_SHARED", REPO / ".." / "shared")).resolve()
RESULTS = REPO / "benchmarks" / "results"
LMO = SHARED / "data" / "lmo"
# The last commit that shipped the CSPDarknet nano (models/bislim6d_lmo_n{,_int8}.onnx),
# which the nano's INT8 and OpenVINO studies measure.
NANO_COMMIT = "3678054"
#: The bislim6d command of this interpreter's environment (a venv need not be on PATH).
BISLIM6D = str(Path(sys.executable).parent / "bislim6d")


def git_file(work: Path, commit: str, path: str) -> Path:
    """The repository's file ``path`` as it was at ``commit``, written into ``work``."""
    blob = subprocess.run(
        ["git", "-C", str(REPO), "show", f"{commit}:{path}"],
        check=True,
        capture_output=True,
    ).stdout
    written = work / Path(path).name
    written.write_bytes(blob)
    return written


def nano_model(work: Path, int8: bool = False) -> Path:
    """The formerly shipped nano's fp32 (or INT8) file, written into ``work`` from git."""
    return git_file(work, NANO_COMMIT, f"models/bislim6d_lmo_n{'_int8' if int8 else ''}.onnx")


def cpu_label() -> str:
    """This CPU's model and its most capable notable instruction set, e.g. ``Intel(R)
    Xeon(R) Processor (amx_int8)``: the key that keeps results of different CPUs apart
    (INT8 arithmetic and all timings depend on it)."""
    machine = machine_info()
    return f"{machine['cpu']} ({machine['isa'][-1] if machine['isa'] else 'no notable ISA read'})"


def add_results_option(parser: argparse.ArgumentParser, flag: str = "--out") -> None:
    """The option naming the folder that ``write_results`` writes to (default
    benchmarks/results), so that a test or trial run need not overwrite the recorded ones."""
    parser.add_argument(flag, type=Path, default=RESULTS, help="folder of the results")


def write_results(name: str, data: dict, markdown_lines: list[str], out: Path = RESULTS) -> None:
    """Write out/name.json (data) and out/name.md (the lines) atomically; print the lines."""
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / f"{name}.json", json.dumps(data, indent=1))
    write_text_atomic(out / f"{name}.md", "\n".join(markdown_lines) + "\n")
    print("\n".join(markdown_lines))


def calibration_folder(work: Path, split: str = "train.txt") -> Path:
    """A new folder ``work/calibration`` of links to the real LM-O frames of ``split``
    (a file in ``splits/``), for INT8 calibration."""
    folder = work / "calibration"
    folder.mkdir()
    for name in (LMO / "splits" / split).read_text().split():
        scene, image = name.split("/")
        (folder / f"{scene}_{image}.png").symlink_to(LMO / "test" / scene / "rgb" / f"{image}.png")
    return folder


def alternating_medians(sessions: dict, feed: dict, rounds: int, runs: int = 10) -> dict:
    """Median ms of ``session.run(None, feed)`` per name of ``sessions`` (onnxruntime or
    anything with that method), timed in alternating rounds of ``runs`` runs after 5
    warm-up runs each, so that machine noise falls on every session alike."""
    times: dict[str, list[float]] = {name: [] for name in sessions}
    for session in sessions.values():
        for _ in range(5):
            session.run(None, feed)
    for _ in range(rounds):
        for name, session in sessions.items():
            for _ in range(runs):
                start = time.perf_counter()
                session.run(None, feed)
                times[name].append(1e3 * (time.perf_counter() - start))
    return {name: float(np.median(values)) for name, values in times.items()}


def score_val_blocks(model: Path, threads: int, **options) -> dict:
    """``val_blocks_scores`` of a model; ``options`` go to the PoseEstimator (pose,
    backend, precision, refine)."""
    return val_blocks_scores(PoseEstimator(model, threads=threads, max_per_class=1, **options))


def val_blocks_scores(estimator: PoseEstimator) -> dict:
    """Mean rates (%) and pooled median depth / rotation errors of an estimator on LM-O
    val_blocks, as ``bislim6d eval ... --split-file splits/val_blocks.txt --targets
    test_targets_bop19.json --max-per-class 1`` scores it (the estimator should keep at
    most 1 detection per class)."""
    dataset = BopDataset(LMO, "test", LMO / "splits" / "val_blocks.txt")
    report = evaluated(estimator, dataset, read_targets(LMO / "test_targets_bop19.json"))
    return {
        **{k: 100 * v for k, v in report.mean.items()},
        "median_depth_pct": report.pooled.median_errors["depth_pct"],
        "median_rot_deg": report.pooled.median_errors["rot_deg"],
    }


def evaluated(
    estimator: PoseEstimator, dataset: BopDataset, targets: Targets | None
) -> EvaluationReport:
    """The estimator's report on every frame of ``dataset`` (``targets``: the instances
    to score, None: all)."""
    return evaluate(
        dataset,
        lambda frame: estimator(read_image(frame.rgb_path), camera=frame.K),
        targets=targets,
    )


def selection_sources(sequences: list[Path]) -> list[tuple[str, BopDataset, Targets | None]]:
    """(name, dataset, targets) of the sets that choose settings, never val_blocks: the
    real LM-O train_blocks frames with their BOP19 targets, then each rendered sequence
    folder (every instance)."""
    real = BopDataset(LMO, "test", LMO / "splits" / "train_blocks.txt")
    sources = [("train_blocks", real, read_targets(LMO / "test_targets_bop19.json"))]
    return sources + [(str(root), BopDataset(root, "train_pbr"), None) for root in sequences]


def synth_command(root: Path) -> str:
    """The ``bislim6d synth`` command that rendered the LM-O dataset ``root`` (from its
    synth_settings.json; the flags left out were at their defaults)."""
    settings = json.loads((root / "synth_settings.json").read_text())
    low, high = settings["scene"]["objects_per_image"]
    sequence = f" --sequence {settings['sequence_frames']}" if "sequence_frames" in settings else ""
    objects = settings["objects"]
    subset = "" if len(objects) == 8 else f" --objects {','.join(map(str, objects))}"
    return (
        f"bislim6d synth ../shared/data/lmo/models {root} --n {settings['n']}{sequence} --seed "
        f"{settings['seed']}{subset} --objects-per-image {low}-{high} --backgrounds "
        "../shared/data/backgrounds --camera ../shared/data/lmo/camera.json"
    )
