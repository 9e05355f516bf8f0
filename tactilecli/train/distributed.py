"""``Dist``: the process's place in a ``torchrun`` launch, for both training loops.

``train_rep`` and ``train_policy`` are DDP-aware: launched by ``torchrun`` (or any launcher that
sets ``WORLD_SIZE`` / ``RANK`` / ``LOCAL_RANK``) each process trains on its share of every batch
and rank 0 writes the files; without those variables the process is the only one and every
call here is a no-op. The process group is gloo on CPU and NCCL on CUDA.
"""

from __future__ import annotations

import os

import torch

__all__ = ["Dist"]


class Dist:
    """Rank, world size and device from the launcher's environment; the group's collectives.

    Args (read from the environment, not passed):
        world: ``WORLD_SIZE`` (1 when unset).
        rank: ``RANK`` (0 when unset).
        local_rank: ``LOCAL_RANK``, the CUDA device of this process (0 when unset).
    """

    def __init__(self) -> None:
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.local_rank = int(os.environ.get("LOCAL_RANK", "0"))

    @property
    def enabled(self) -> bool:
        """Whether there are other processes (``world`` > 1)."""
        return self.world > 1

    @property
    def main(self) -> bool:
        """Rank 0: the process that writes the files."""
        return self.rank == 0

    @property
    def device(self) -> torch.device:
        return torch.device(f"cuda:{self.local_rank}" if torch.cuda.is_available() else "cpu")

    def start(self) -> None:
        """Join the process group (once); nothing for a single process."""
        if self.enabled and not torch.distributed.is_initialized():
            torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")

    def barrier(self) -> None:
        if self.enabled:
            torch.distributed.barrier()

    def mean(self, value: float) -> float:
        """``value`` averaged over the processes (itself for one)."""
        if not self.enabled:
            return value
        t = torch.tensor([value], dtype=torch.float64)
        torch.distributed.all_reduce(t)
        return float(t.item()) / self.world

    def stop(self) -> None:
        """Leave the process group (after the last barrier)."""
        if self.enabled and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()
