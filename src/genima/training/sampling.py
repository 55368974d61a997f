"""A step-indexed random sampler so that a resumed run sees exactly the batches the uninterrupted run would.

Lightning restarts a map-style data loader from the beginning of its epoch on resume; this sampler instead
asks for the trainer's global step when iteration starts and continues the same stream of shuffled indices
from there. Each virtual epoch is a fresh permutation seeded by ``(seed, epoch)``; ranks take interleaved
positions, so DDP shards without Lightning's DistributedSampler.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import torch
from torch.utils.data import Sampler


class StepSampler(Sampler[int]):
    def __init__(self, num_items: int, seed: int, samples_per_step: int,
                 start_step: Callable[[], int] = lambda: 0, rank: int = 0, world_size: int = 1,
                 shuffle: bool = True):
        if num_items <= 0:
            raise ValueError("cannot sample from an empty dataset")
        self.num_items, self.seed, self.samples_per_step = num_items, seed, samples_per_step
        self.start_step = start_step
        self.rank, self.world_size, self.shuffle = rank, world_size, shuffle
        self._perm_epoch = -1
        self._perm = torch.arange(num_items)

    def _permutation(self, epoch: int) -> torch.Tensor:
        if epoch != self._perm_epoch:
            if self.shuffle:
                g = torch.Generator().manual_seed(self.seed * 1_000_003 + epoch)
                self._perm = torch.randperm(self.num_items, generator=g)
            self._perm_epoch = epoch
        return self._perm

    def index_at(self, position: int) -> int:
        """The dataset index at a global sample position (over all ranks)."""
        epoch, offset = divmod(position, self.num_items)
        return int(self._permutation(epoch)[offset])

    def __iter__(self) -> Iterator[int]:
        # Deliberately endless and without ``__len__``: Lightning then runs one open-ended epoch that
        # ``max_steps`` ends, and a resumed run never has to reconcile epoch boundaries.
        q = self.start_step() * self.samples_per_step
        while True:
            yield self.index_at(q * self.world_size + self.rank)
            q += 1
