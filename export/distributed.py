"""Data-parallel training across processes: torchrun's environment, the process group,
and the per-rank share of every epoch's samples.

``torchrun --nproc_per_node N bislim6d train ...`` starts N copies of the command with
RANK, WORLD_SIZE, LOCAL_RANK and LOCAL_WORLD_SIZE set; without them the run is one
process and nothing here is used beyond ``Cluster.single()``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch.utils.data import Sampler


@dataclass(frozen=True)
class Cluster:
    """Where this process sits among the training processes.

    Attributes:
        rank: global index of this process, 0 .. world_size - 1 (0 logs and saves).
        world_size: number of processes training one model.
        local_rank: index among the processes of this machine (picks the GPU).
        local_world_size: processes on this machine (they share its cores).
    """

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    local_world_size: int = 1

    @property
    def is_main(self) -> bool:
        """Whether this process logs, validates and writes the run folder."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @classmethod
    def from_env(cls) -> Cluster:
        """The cluster torchrun describes in the environment (one process without it).

        Raises:
            ValueError: the variables are set but not consistent.
        """
        env = os.environ
        if "WORLD_SIZE" not in env:
            return cls()
        try:
            world = int(env["WORLD_SIZE"])
            rank, local = int(env.get("RANK", "0")), int(env.get("LOCAL_RANK", "0"))
            local_world = int(env.get("LOCAL_WORLD_SIZE", world))
        except ValueError:
            names = "RANK, WORLD_SIZE, LOCAL_RANK, LOCAL_WORLD_SIZE"
            raise ValueError(f"torchrun variables {names} must be integers") from None
        if not (0 <= rank < world and 0 <= local < local_world <= world):
            raise ValueError(
                f"inconsistent torchrun variables: RANK={rank} WORLD_SIZE={world} "
                f"LOCAL_RANK={local} LOCAL_WORLD_SIZE={local_world}"
            )
        return cls(rank, world, local, local_world)


def start_process_group(cluster: Cluster, device: torch.device) -> None:
    """Join the other processes: NCCL between GPUs, gloo on CPUs (no-op for one process).

    The rendezvous address comes from torchrun (MASTER_ADDR / MASTER_PORT).
    """
    if cluster.distributed and not dist.is_initialized():
        backend = "nccl" if device.type == "cuda" else "gloo"
        dist.init_process_group(backend, rank=cluster.rank, world_size=cluster.world_size)


def stop_process_group() -> None:
    """Leave the process group if this process joined one."""
    if dist.is_initialized():
        dist.destroy_process_group()


def sum_over_ranks(values: dict[str, float], device: torch.device) -> dict[str, float]:
    """Each value summed over all processes (returned unchanged for one process)."""
    if not dist.is_initialized() or not values:
        return values
    keys = sorted(values)
    total = torch.tensor([values[k] for k in keys], dtype=torch.float64, device=device)
    dist.all_reduce(total)
    return dict(zip(keys, total.tolist(), strict=True))


class EpochSampler(Sampler[tuple[int, int]]):
    """This rank's (epoch, frame index) keys of one epoch, drawn by the source weights.

    The whole epoch, ``steps * batch_size * world_size`` frames, is drawn with a generator
    seeded by (seed, epoch), so every rank draws the same list; batch k of rank r is its
    slice ``[(k * world + r) * batch, (k * world + r + 1) * batch)``. The union of the
    ranks' batch k is therefore batch k of one process with ``world`` times the batch,
    and one process (world 1) draws exactly what ``WeightedRandomSampler`` would.

    Args:
        weights: (frames,) sampling weight of every frame.
        steps: optimiser steps per epoch.
        batch_size: frames per step on this rank.
        cluster: this process's place (rank, world size).
        seed: the run's seed.
    """

    def __init__(
        self, weights: torch.Tensor, steps: int, batch_size: int, cluster: Cluster, seed: int
    ) -> None:
        self.weights, self.steps, self.batch_size = weights, steps, batch_size
        self.cluster, self.seed = cluster, seed
        self.epoch, self.start_step = 0, 0

    def set_epoch(self, epoch: int, start_step: int = 0) -> None:
        """Draw epoch ``epoch`` next, skipping its first ``start_step`` steps (resume)."""
        self.epoch, self.start_step = epoch, start_step

    def __len__(self) -> int:
        return (self.steps - self.start_step) * self.batch_size

    def __iter__(self) -> Iterator[tuple[int, int]]:
        world, batch = self.cluster.world_size, self.batch_size
        generator = torch.Generator().manual_seed(self.seed * 100_003 + self.epoch)
        drawn = torch.multinomial(
            self.weights, self.steps * batch * world, replacement=True, generator=generator
        )
        per_step = drawn.view(self.steps, world, batch)[self.start_step :, self.cluster.rank]
        for index in per_step.flatten().tolist():
            yield self.epoch, index
