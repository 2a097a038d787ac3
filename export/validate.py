"""Validation during training: export the EMA model to ONNX and score it with the runtime.

What is scored is exactly what would ship: the exported graph, run by ``PoseEstimator``
(letterbox, decoding, NMS, PnP) and the runtime's BOP evaluation.
"""

from __future__ import annotations

from pathlib import Path

from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import evaluate, read_targets
from bislim6d.runtime.image import read_image

from .config import TrainConfig
from .nn.model import PoseNet
from .onnx_export import export_onnx, model_spec, training_objects

VAL_CONF = 0.1
TARGETS_FILE = "test_targets_bop19.json"


def make_validator(run_dir: Path):
    """A Trainer validation hook: writes ``run_dir/val.onnx``, returns val_* metrics and
    ``score`` = mean of 2D projection (5 px) and ADD(-S) (0.1 d) rates."""
    dataset_cache: dict[str, BopDataset] = {}

    def validate(model: PoseNet, config: TrainConfig, epoch: int) -> dict[str, float]:
        source = config.data.val
        if source.root not in dataset_cache:
            dataset_cache[source.root] = BopDataset(source.root, source.split, source.split_file)
        dataset = dataset_cache[source.root]
        targets_path = Path(source.root) / TARGETS_FILE
        targets = read_targets(targets_path) if targets_path.is_file() else None
        onnx_path = run_dir / "val.onnx"
        spec = model_spec(config, training_objects(config), model.strides, None, {"epoch": epoch})
        export_onnx(model, spec, onnx_path)
        estimator = PoseEstimator(onnx_path, conf=VAL_CONF)
        report = evaluate(dataset, lambda f: estimator(read_image(f.rgb_path), camera=f.K), targets)
        m = report.mean
        metrics = {f"val_{k}": v for k, v in m.items()}
        metrics["score"] = 0.5 * (m["proj_5px"] + m["add_s_01d"])
        return metrics

    return validate
