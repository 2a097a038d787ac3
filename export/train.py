"""Training loop: warm-up + cosine schedule, EMA, clipping, per-epoch checkpoints, resume,
one process or several (torchrun, DistributedDataParallel).

Reproducibility: the frames of epoch e are drawn by a sampler seeded with (seed, e) and
frame i in epoch e is augmented from the stream (seed, e, i), so a run resumed from a
checkpoint (at the end of an epoch or after ``max_steps`` within one) continues exactly
as the uninterrupted run would. Under torchrun each process takes its slice of every
epoch's draw (distributed.EpochSampler); gradients are averaged across processes, and
process 0 alone keeps the EMA, validates, logs and writes the run folder.
"""

from __future__ import annotations

import copy
import csv
import itertools
import math
import os
import resource
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader
from tqdm import tqdm

from .checkpoint import load_checkpoint, load_checkpoint_weights, save_checkpoint
from .config import TrainConfig
from .data import EpochSamples, PoseDataset, collate, load_photos
from .decode import predictor_grid
from .distributed import Cluster, EpochSampler, start_process_group, sum_over_ranks
from .fake_quant import FakeQuantization
from .loss import ObjectShapes, PoseLoss
from .nn.model import PoseNet
from .onnx_import import load_onnx_weights, recalibrate_batchnorm
from .targets import assign_targets

#: Validation hook: (EMA model, config, epoch) -> metrics (higher "score" is better).
Validator = Callable[[PoseNet, TrainConfig, int], dict[str, float]]


class ModelEMA:
    """Exponential moving average of the weights, with YOLOv5's ramp-up of the decay."""

    def __init__(self, model: PoseNet, decay: float, ramp: float = 500.0) -> None:
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.decay, self.ramp, self.updates = decay, ramp, 0

    @torch.no_grad()
    def update(self, model: PoseNet) -> None:
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.ramp))
        source = model.state_dict()
        for name, value in self.model.state_dict().items():
            if value.dtype.is_floating_point:
                value.mul_(d).add_(source[name].detach(), alpha=1 - d)
            else:
                value.copy_(source[name])


def learning_rate(config: TrainConfig, step: int, steps_per_epoch: int) -> float:
    """Linear warm-up for ``warmup_epochs``, then cosine decay to ``final_lr_fraction``."""
    s = config.schedule
    warmup = max(1, int(s.warmup_epochs * steps_per_epoch))
    total = max(warmup + 1, s.epochs * steps_per_epoch)
    if step < warmup:
        return s.lr * (step + 1) / warmup
    progress = (step - warmup) / (total - warmup)
    return s.lr * (
        s.final_lr_fraction + (1 - s.final_lr_fraction) * 0.5 * (1 + math.cos(math.pi * progress))
    )


def cpu_seconds() -> float:
    """CPU time (user + system, s) of this process and its finished children (data workers).

    The budget of a run whatever else shares the machine: wall time is not.
    """
    own, children = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def cpu_has_amx() -> bool:
    """Whether this CPU has AMX bf16 tiles (Linux; False where it cannot tell)."""
    try:
        return "amx_bf16" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def autocast_dtype(amp: str, device: torch.device) -> torch.dtype | None:
    """The autocast dtype of ``schedule.amp`` on ``device``; None: full fp32.

    ``auto`` takes bf16 where the hardware runs it fast (CUDA with bf16, CPUs with AMX);
    elsewhere it stays in fp32: on AVX2-only CPUs bf16 convolutions are emulated and
    several times slower, and with AVX512-BF16 but no AMX (a 2-core AMD EPYC) bf16 steps
    were no faster (benchmarks/results/train_amp_zen5.md). ``fp16`` (CUDA only) trains
    with a gradient scaler.
    """
    if amp == "off":
        return None
    if amp == "bf16":
        return torch.bfloat16
    if amp == "fp16":
        if device.type != "cuda":
            raise ValueError("schedule.amp=fp16 needs a CUDA device (on CPUs use bf16 or off)")
        return torch.float16
    if amp != "auto":
        raise ValueError(f"schedule.amp must be auto, bf16, fp16 or off, not {amp!r}")
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else None
    return torch.bfloat16 if cpu_has_amx() else None


def torch_memory_format(name: str) -> torch.memory_format:
    """The torch layout of ``schedule.memory_format`` (channels_last or contiguous)."""
    return torch.channels_last if name == "channels_last" else torch.contiguous_format


def _device(name: str, cluster: Cluster) -> torch.device:
    """The training device; each process of a multi-GPU run takes GPU ``local_rank``."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    device = torch.device(name)
    if device.type == "cuda" and cluster.distributed:
        device = torch.device("cuda", cluster.local_rank)
    if device.type == "cuda" and device.index is not None:
        torch.cuda.set_device(device)  # NCCL and pinned-memory copies use the current GPU
    return device


def _optimizer(model: PoseNet, config: TrainConfig) -> torch.optim.Optimizer:
    s = config.schedule
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        (no_decay if p.ndim <= 1 or name.endswith(".bias") else decay).append(p)
    groups = [
        {"params": decay, "weight_decay": s.weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]
    if s.optimizer == "sgd":
        return torch.optim.SGD(groups, lr=s.lr, momentum=s.momentum, nesterov=True)
    if s.optimizer == "adamw":
        return torch.optim.AdamW(groups, lr=s.lr)
    raise ValueError(f"unknown optimizer {s.optimizer!r} (adamw or sgd)")


def training_dataset(config: TrainConfig) -> PoseDataset:
    """The augmented training frames of ``config`` (its sources, occluders and seed)."""
    return PoseDataset(
        config.data.train,
        config.obj_ids,
        config.input_size,
        config.augment,
        load_photos(config.data.occluders),
        config.data.min_visib,
        config.schedule.seed,
        config.crop_size,
    )


def training_loader(
    dataset: PoseDataset,
    config: TrainConfig,
    steps: int,
    cluster: Cluster | None = None,
    pin_memory: bool = False,
) -> DataLoader:
    """``steps`` batches per epoch of this process's frames, drawn by the source weights.

    ``loader.sampler.set_epoch(e)`` picks the epoch (0 at first); the workers
    (``schedule.workers``) persist across epochs. ``pin_memory`` for CUDA training.
    """
    s = config.schedule
    sampler = EpochSampler(
        dataset.mixing_weights(), steps, s.batch_size, cluster or Cluster(), s.seed
    )
    return DataLoader(
        EpochSamples(dataset),
        s.batch_size,
        sampler=sampler,
        num_workers=s.workers,
        collate_fn=collate,
        drop_last=True,
        pin_memory=pin_memory,
        persistent_workers=s.workers > 0,
    )


class Trainer:
    """Trains one model; ``run()`` goes until ``schedule.epochs`` or ``max_steps``.

    Args:
        config: the training configuration.
        out_dir: run folder (checkpoints last.pt / best.pt, log.csv, plots).
        validator: optional validation hook, run every ``val_every`` epochs (process 0).
        resume: continue from ``out_dir/last.pt`` (every process reads it).
        cluster: this process among the training processes (default: from torchrun's
            environment, one process without it).
    """

    def __init__(
        self,
        config: TrainConfig,
        out_dir: Path,
        validator: Validator | None = None,
        resume: bool = False,
        cluster: Cluster | None = None,
    ) -> None:
        self.config, self.out_dir, self.validator = config, Path(out_dir), validator
        self.cluster = cluster or Cluster.from_env()
        s = config.schedule
        cores = max(1, (os.cpu_count() or 1) // self.cluster.local_world_size)
        torch.set_num_threads(s.threads or cores)
        torch.manual_seed(s.seed)
        self.device = _device(s.device, self.cluster)
        if s.sync_bn and self.cluster.distributed and self.device.type != "cuda":
            raise ValueError("schedule.sync_bn needs CUDA (torch's SyncBatchNorm runs on GPUs)")
        start_process_group(self.cluster, self.device)
        self.memory_format = torch_memory_format(s.memory_format)
        self.model = PoseNet(config.network_config()).to(
            self.device, memory_format=self.memory_format
        )
        self.dataset = training_dataset(config)
        self.grid = predictor_grid(
            config.train_size, self.model.strides, self.model.head.num_anchors, config.anchors
        )
        self.loss = PoseLoss(
            config.loss,
            self.grid,
            config.input_size,
            ObjectShapes.of([self.dataset.objects[o] for o in config.obj_ids]),
            self.model.head.num_direct,
        )
        self.steps_per_epoch = max(1, s.epoch_size // (s.batch_size * self.cluster.world_size))
        self.loader = training_loader(
            self.dataset,
            config,
            self.steps_per_epoch,
            self.cluster,
            pin_memory=self.device.type == "cuda",
        )
        self.amp_dtype = autocast_dtype(s.amp, self.device)
        self.scaler = torch.amp.GradScaler(
            self.device.type, enabled=self.amp_dtype == torch.float16
        )
        if config.init and not resume:
            self._initialise(config.init)
        elif config.pretrained and not resume and hasattr(self.model.backbone, "body"):
            self.model.backbone.body.load_imagenet()
        if s.sync_bn and self.cluster.distributed:
            self.model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(self.model)
        self.ema = ModelEMA(self.model, s.ema_decay) if self.cluster.is_main else None
        # after the EMA copy: the averaged weights stay a plain fp32 network
        self.fake_quant = self._fake_quantization() if s.quantization_aware else None
        self.optimizer = _optimizer(self.model, config)
        self.epoch, self.best_score, self.history = 0, -math.inf, []
        #: where an interrupted epoch resumes: its steps done and their loss sums
        self.epoch_step, self.epoch_sums = 0, {}
        self._ddp: DistributedDataParallel | None = None
        self._ddp_trainable: tuple[bool, ...] = ()
        if resume:
            self._restore(load_checkpoint(self.out_dir / "last.pt"))

    def _fake_quantization(self) -> FakeQuantization:
        """The INT8 rounding of everything the export quantizes (all but the heads)."""
        example = torch.zeros(1, 3, *self.config.train_size, device=self.device)
        fp32 = [m for m in (self.model.head, self.model.magic_cube) if m is not None]
        return FakeQuantization(
            self.model, example.contiguous(memory_format=self.memory_format), skip=fp32
        )

    def _initialise(self, path: str, batches: int = 4) -> None:
        """Start from a checkpoint's EMA weights, or from an exported model's weights with
        the BatchNorms fitted to ``batches`` batches."""
        if Path(path).suffix == ".pt":
            load_checkpoint_weights(self.model, path)
            return
        load_onnx_weights(self.model, path)
        self.loader.sampler.set_epoch(0)
        images = torch.cat([b[0] for b in itertools.islice(self.loader, batches)])
        recalibrate_batchnorm(self.model, images.to(self.device))

    def _restore(self, state: dict) -> None:
        saved_world = state.get("world_size", 1)
        if saved_world != self.cluster.world_size:
            raise ValueError(
                f"{self.out_dir / 'last.pt'} was trained by {saved_world} process(es): "
                f"resume it with as many (torchrun --nproc_per_node ...), not "
                f"{self.cluster.world_size}"
            )
        self.model.load_state_dict(state["model"])
        if self.ema is not None:
            self.ema.model.load_state_dict(state["ema"])
            self.ema.updates = state["ema_updates"]
        self.optimizer.load_state_dict(state["optimizer"])
        if "scaler" in state:
            self.scaler.load_state_dict(state["scaler"])
        self.best_score = state["best_score"]
        self.history = state["history"]
        self.epoch_step = state.get("epoch_step", 0)
        self.epoch_sums = state.get("epoch_sums", {}) if self.cluster.is_main else {}
        self.epoch = state["epoch"] + (0 if self.epoch_step else 1)

    def _network(self) -> torch.nn.Module:
        """The model as this step runs it: across processes, wrapped in DDP.

        DDP averages the gradients of the parameters that were trainable when it was
        made, so it is made again when that set changes (a backbone unfreezing).
        """
        if not self.cluster.distributed:
            return self.model
        trainable = tuple(p.requires_grad for p in self.model.parameters())
        if self._ddp is None or trainable != self._ddp_trainable:
            device_ids = [self.device.index] if self.device.type == "cuda" else None
            self._ddp = DistributedDataParallel(self.model, device_ids=device_ids)
            self._ddp_trainable = trainable
        return self._ddp

    def train_step(
        self, images: torch.Tensor, keypoints: list, classes: list, direct: list, step: int
    ) -> dict:
        """One optimiser step; returns this process's loss terms (floats)."""
        for group in self.optimizer.param_groups:
            group["lr"] = learning_rate(self.config, step, self.steps_per_epoch)
        targets = assign_targets(
            keypoints,
            classes,
            self.grid,
            self.model.strides,
            self.config.train_size,
            self.config.anchors,
            direct,
        )
        self.model.train()
        self._hold_frozen()
        network = self._network()
        with torch.autocast(
            self.device.type, self.amp_dtype or torch.float32, enabled=self.amp_dtype is not None
        ):
            inputs = images.to(self.device, non_blocking=True, memory_format=self.memory_format)
            raw, magic = network(inputs, auxiliary=True)
        total, terms = self.loss(raw.float(), targets, self.epoch)
        if self.model.magic_cube is not None:
            total = total + self.config.loss.l_magic * magic.float()
            terms["magic"] = float(magic.detach())
        self.optimizer.zero_grad(set_to_none=True)
        self.scaler.scale(total).backward()
        self.scaler.unscale_(self.optimizer)
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.config.schedule.grad_clip)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        if self.ema is not None:
            self.ema.update(self.model)
        return {"loss": float(total.detach()), **terms, "positives": len(targets)}

    def frozen_modules(self) -> list[torch.nn.Module]:
        """The backbone modules held still in the current epoch (``schedule.freeze_blocks``)."""
        s = self.config.schedule
        body = getattr(self.model.backbone, "body", None)
        thawed = s.unfreeze_epoch is not None and self.epoch >= s.unfreeze_epoch
        if body is None or s.freeze_blocks == 0 or thawed:
            return []
        return body.frozen_modules(s.freeze_blocks)

    def _hold_frozen(self) -> None:
        """No gradients for the frozen modules, and their BatchNorms keep their statistics
        (every BatchNorm does with ``schedule.fixed_batchnorm``)."""
        modules = self.frozen_modules()
        frozen = {id(p) for m in modules for p in m.parameters()}
        for p in self.model.parameters():
            p.requires_grad_(id(p) not in frozen)
        if self.config.schedule.fixed_batchnorm:
            modules += [
                m
                for m in self.model.modules()
                if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)
            ]
        for module in modules:
            module.eval()

    def run(self, max_steps: int | None = None) -> list[dict]:
        """Train; stop after ``max_steps`` optimiser steps in this call if given (and save)."""
        steps_done = 0
        while self.epoch < self.config.schedule.epochs:
            start, cpu_start = time.time(), cpu_seconds()
            first, sums = self.epoch_step, dict(self.epoch_sums)
            self.loader.sampler.set_epoch(self.epoch, first)
            bar = tqdm(
                self.loader,
                total=self.steps_per_epoch,
                initial=first,
                desc=f"epoch {self.epoch}",
                dynamic_ncols=True,
                leave=False,
                disable=not self.cluster.is_main,
            )
            for i, (images, keypoints, classes, direct) in enumerate(bar, start=first):
                terms = self.train_step(
                    images, keypoints, classes, direct, self.epoch * self.steps_per_epoch + i
                )
                for k, v in terms.items():
                    sums[k] = sums.get(k, 0.0) + v
                bar.set_postfix(
                    {k: f"{v / (i + 1):.3f}" for k, v in sums.items() if k != "positives"}
                )
                steps_done += 1
                if max_steps is not None and steps_done >= max_steps:
                    bar.close()
                    # the sums of all processes so far; process 0 carries them on resume
                    self.epoch_step = i + 1
                    self.epoch_sums = sum_over_ranks(sums, self.device)
                    self._save({})  # the weights so far (an unfinished epoch, not validated)
                    return self.history
            bar.close()
            self.epoch_step, self.epoch_sums = 0, {}
            self._end_epoch(sums, time.time() - start, cpu_seconds() - cpu_start)
            self.epoch += 1
        return self.history

    def _end_epoch(self, sums: dict[str, float], seconds: float, cpu: float) -> None:
        """Log the epoch's mean loss terms over all steps and processes, validate, save."""
        totals = sum_over_ranks({**sums, "cpu_seconds": cpu}, self.device)
        steps = self.steps_per_epoch * self.cluster.world_size
        record = {
            "epoch": self.epoch,
            "seconds": seconds,
            "cpu_seconds": totals.pop("cpu_seconds"),
            "lr": self.optimizer.param_groups[0]["lr"],
            **{k: v / steps for k, v in totals.items()},
        }
        if not self.cluster.is_main:
            return
        record.update(self._validate())
        self.history.append(record)
        self._save(record)
        tqdm.write(
            " ".join(
                f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in record.items()
            )
        )

    def _validate(self) -> dict[str, float]:
        s = self.config.schedule
        last = self.epoch == s.epochs - 1
        if self.validator is None or not (last or (self.epoch + 1) % s.val_every == 0):
            return {}
        return self.validator(self.ema.model, self.config, self.epoch)

    def _save(self, record: dict) -> None:
        """Write last.pt (and best.pt) from process 0; the others write nothing."""
        if not self.cluster.is_main:
            return
        state = {
            "config": self.config.to_dict(),
            "world_size": self.cluster.world_size,
            "model": self.model.state_dict(),
            "ema": self.ema.model.state_dict(),
            "ema_updates": self.ema.updates,
            "optimizer": self.optimizer.state_dict(),
            "scaler": self.scaler.state_dict(),
            "epoch": self.epoch,
            "epoch_step": self.epoch_step,
            "epoch_sums": self.epoch_sums,
            "best_score": self.best_score,
            "history": self.history,
        }
        score = record.get("score")
        if score is not None and score > self.best_score:
            self.best_score = state["best_score"] = score
            save_checkpoint(state, self.out_dir / "best.pt")
        save_checkpoint(state, self.out_dir / "last.pt")
        if self.validator is None:  # nothing to choose by: the latest weights are the best
            save_checkpoint(state, self.out_dir / "best.pt")
        write_log(self.history, self.out_dir / "log.csv")


def write_log(history: list[dict], path: Path) -> None:
    """The per-epoch records as CSV (atomic)."""
    keys = sorted({k for r in history for k in r}, key=lambda k: (k != "epoch", k))
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, keys)
        writer.writeheader()
        writer.writerows(history)
    tmp.replace(path)
