"""Training across processes (torchrun / DDP on gloo, localhost): every process takes its
share of each epoch, ends with the same weights, matches one process with the whole
batch, and resumes exactly."""

from __future__ import annotations

import csv
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp
from click.testing import CliRunner

from bislim6d.export.cli import export
from bislim6d.export.config import TrainConfig, config_from_dict, load_config
from bislim6d.export.distributed import Cluster, EpochSampler, stop_process_group
from bislim6d.export.targets import Targets
from bislim6d.export.train import Trainer
from bislim6d.runtime.model import load_model

from .cube_dataset import write_cube_dataset

REPO = Path(__file__).resolve().parents[2]
WORLD = 2
BATCHNORM_STATISTICS = ("running_mean", "running_var", "num_batches_tracked")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _train_rank(
    rank: int, config: TrainConfig, out: Path, port: int, max_steps: int | None, resume: bool
) -> None:
    """One of WORLD processes (what torchrun starts): train, then save this rank's weights."""
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    cluster = Cluster(rank, WORLD, rank, WORLD)
    trainer = Trainer(config, out, resume=resume, cluster=cluster)
    trainer.run(max_steps)
    torch.save(trainer.model.state_dict(), out / f"rank{rank}.pt")
    stop_process_group()


def _train_processes(
    config: TrainConfig, out: Path, max_steps: int | None = None, resume: bool = False
) -> list[dict]:
    out.mkdir(exist_ok=True)
    args = (config, out, _free_port(), max_steps, resume)
    mp.spawn(_train_rank, args, nprocs=WORLD)
    return [torch.load(out / f"rank{r}.pt") for r in range(WORLD)]


@pytest.fixture(scope="module")
def cube_config(tmp_path_factory) -> TrainConfig:
    root = tmp_path_factory.mktemp("cube")
    write_cube_dataset(root, 6)
    path = root / "cube.yaml"
    path.write_text(
        "name: cube\nnetwork: bislim\nsize: n\ninput_size: [128, 128]\nobj_ids: [1]\n"
        f"class_names: [cube]\ndata:\n  train: [{{root: {root}}}]\n"
    )
    overrides = ["schedule.epochs=2", "schedule.epoch_size=12", "schedule.batch_size=2"]
    overrides += ["schedule.workers=0", "schedule.threads=1", "schedule.lr=0.001"]
    overrides += ["schedule.amp='off'"]  # exact sums: no bf16 autocast on CPUs with AMX
    return load_config(path, overrides)


def _with_batch(config: TrainConfig, batch_size: int) -> TrainConfig:
    config = config_from_dict(config.to_dict())
    config.schedule.batch_size = batch_size
    return config


def _distance(a: dict, b: dict) -> float:
    """Euclidean distance between two sets of parameters (BatchNorm statistics left out)."""
    keys = [k for k in a if not k.endswith(BATCHNORM_STATISTICS)]
    return float(torch.sqrt(sum(((a[k] - b[k]) ** 2).sum() for k in keys)))


class _PerProcessBatches(torch.nn.Module):
    """The network run on each process's share of a batch separately (its BatchNorm
    statistics are those of the share, as on each process without SyncBatchNorm)."""

    def __init__(self, model: torch.nn.Module) -> None:
        super().__init__()
        self.model = model

    def forward(self, images: torch.Tensor, auxiliary: bool = False):
        raw = torch.cat([self.model(share) for share in images.chunk(WORLD)])
        return (raw, raw.new_zeros(())) if auxiliary else raw


class _OneProcessAsTwo(Trainer):
    """One process with the doubled batch, each half treated as one process treats its own:
    BatchNorm over the half, and the loss normalised per half then averaged (DDP averages
    the processes' gradients of their own losses)."""

    def _network(self) -> torch.nn.Module:
        return _PerProcessBatches(self.model)

    def train_step(self, images, keypoints, classes, direct, step):
        whole = self.loss

        def per_share(raw, targets, epoch):
            share = raw.shape[0] // WORLD
            losses = [
                whole(raw[r * share : (r + 1) * share], _share(targets, r, share), epoch)
                for r in range(WORLD)
            ]
            return sum(total for total, _ in losses) / WORLD, losses[0][1]

        self.loss = per_share
        try:
            return super().train_step(images, keypoints, classes, direct, step)
        finally:
            self.loss = whole


def _share(targets: Targets, rank: int, share: int) -> Targets:
    """The positives of images [rank * share, (rank + 1) * share), renumbered from 0."""
    first = rank * share
    keep = (targets.batch_index >= first) & (targets.batch_index < first + share)
    return Targets(
        targets.batch_index[keep] - first,
        targets.predictor[keep],
        targets.keypoints[keep],
        targets.class_id[keep],
        targets.direct[keep],
    )


def test_the_processes_share_every_epoch_as_one_process_with_the_whole_batch() -> None:
    weights = torch.rand(17, dtype=torch.double)
    whole = EpochSampler(weights, 3, 4 * WORLD, Cluster(), seed=7)
    ranks = [EpochSampler(weights, 3, 4, Cluster(r, WORLD, r, WORLD), seed=7) for r in (0, 1)]
    for sampler in (whole, *ranks):
        sampler.set_epoch(5)
    one = [index for _, index in whole]
    shares = [[index for _, index in sampler] for sampler in ranks]
    for step in range(3):
        together = sum((share[step * 4 : (step + 1) * 4] for share in shares), [])
        assert together == one[step * 8 : (step + 1) * 8]
    ranks[1].set_epoch(5, start_step=2)  # resuming after two steps of epoch 5
    assert [index for _, index in ranks[1]] == shares[1][8:]
    ranks[1].set_epoch(6)
    assert [index for _, index in ranks[1]] != shares[1], "each epoch draws anew"
    assert all(epoch == 6 for epoch, _ in ranks[1])


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"WORLD_SIZE": "2", "RANK": "2"}, "inconsistent"),
        ({"WORLD_SIZE": "two"}, "must be integers"),
    ],
)
def test_inconsistent_torchrun_variables_are_refused(monkeypatch, env, message) -> None:
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    with pytest.raises(ValueError, match=message):
        Cluster.from_env()


def test_two_processes_hold_the_same_weights_as_one_with_the_doubled_batch(
    cube_config, tmp_path
) -> None:
    # SGD: a step is linear in the gradient, so the weights compare the gradients (Adam's
    # first steps move every weight by about lr whatever its gradient's size).
    config = _with_batch(cube_config, 2)
    config.schedule.optimizer, config.schedule.lr, config.schedule.epochs = "sgd", 0.01, 1
    ranks = _train_processes(config, tmp_path / "two", max_steps=3)
    # BatchNorm statistics are rank 0's (DDP broadcasts them before every forward pass);
    # after the last step each rank holds its own, so the parameters must agree.
    assert _distance(ranks[0], ranks[1]) == 0.0, "the processes' weights diverged"
    doubled = _with_batch(config, 2 * WORLD)
    initial = Trainer(doubled, tmp_path / "initial", cluster=Cluster()).model.state_dict()
    one = _OneProcessAsTwo(doubled, tmp_path / "one", cluster=Cluster())
    one.run(max_steps=3)
    moved = _distance(one.model.state_dict(), initial)
    # The same frames, the same steps: only the order of float additions differs.
    assert _distance(one.model.state_dict(), ranks[0]) <= 1e-5 * moved
    # The plain doubled batch is another optimisation at this size (BatchNorm over 4 frames
    # instead of 2, the loss normalised over all positives): measured 1.4x the distance the
    # weights moved, so no tolerance on it would tell a correct run from a broken one.
    plain = Trainer(doubled, tmp_path / "plain", cluster=Cluster())
    plain.run(max_steps=3)
    assert _distance(plain.model.state_dict(), ranks[0]) > 0.1 * moved


def test_an_interrupted_two_process_run_resumes_exactly(cube_config, tmp_path) -> None:
    straight = _train_processes(cube_config, tmp_path / "straight")
    _train_processes(cube_config, tmp_path / "resumed", max_steps=4)  # within epoch 1 of 2
    resumed = _train_processes(cube_config, tmp_path / "resumed", resume=True)
    for rank in range(WORLD):
        assert _distance(straight[rank], resumed[rank]) == 0.0
    losses = [_losses(tmp_path / run / "log.csv") for run in ("straight", "resumed")]
    assert losses[0] == losses[1]


def _losses(log: Path) -> list[str]:
    with open(log, newline="") as f:
        return [row["loss"] for row in csv.DictReader(f)]


def test_torchrun_trains_the_smoke_config_into_one_checkpoint_that_exports(tmp_path) -> None:
    torchrun = shutil.which("torchrun", path=str(Path(sys.executable).parent))
    bislim6d = shutil.which("bislim6d", path=str(Path(sys.executable).parent))
    out = tmp_path / "run"
    command = [torchrun, "--nproc_per_node", str(WORLD), "--standalone", bislim6d, "train"]
    command += [str(REPO / "configs" / "smoke.yaml"), "--max-steps", "4", "--out", str(out)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"x {WORLD} processes" in result.stdout
    assert sorted(p.name for p in out.iterdir()) == ["best.pt", "curves.png", "last.pt", "log.csv"]
    state = torch.load(out / "last.pt", weights_only=False)
    assert state["world_size"] == WORLD
    result = CliRunner().invoke(export, [str(out / "last.pt")])
    assert result.exit_code == 0, result.output
    assert load_model(out / "smoke.onnx")[1].training["processes"] == WORLD
