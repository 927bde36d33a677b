"""Where training images come from: the :class:`TrainSource` protocol and :class:`DatasetSource`.

A source addresses its samples by a global index (0, 1, 2, ...), deterministically per index, so
a run resumed from its checkpoint sees the same images as one that never stopped. Datasets on
disk are a :class:`DatasetSource`; the 2D synthesis on the fly is a
:class:`~pilepick.data.dataset.SyntheticPileDataset`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from torch import Tensor
from torch.utils.data import ConcatDataset

from pilepick.core.errors import InvalidArgumentError
from pilepick.data.dataset import PileDataset, Target
from pilepick.data.records import Category

__all__ = ["DatasetSource", "TrainSource"]


class TrainSource(Protocol):
    """Training samples addressed by a global index (0, 1, 2, ...), deterministic per index."""

    categories: list[Category]

    def sample(self, index: int) -> tuple[Tensor, Target]: ...

    def describe(self) -> dict[str, Any]: ...


class DatasetSource:
    """One or more datasets on disk, read as one list of images (in the order given), visited in a
    new seeded permutation every epoch. Several datasets must name their classes alike."""

    def __init__(self, dataset: PileDataset | Sequence[PileDataset], seed: int) -> None:
        datasets = [dataset] if isinstance(dataset, PileDataset) else list(dataset)
        if not datasets:
            raise InvalidArgumentError("DatasetSource needs at least one dataset, got none")
        first = datasets[0].class_names
        for part in datasets:
            if len(part) == 0:
                raise InvalidArgumentError(f"training dataset {str(part.path)!r} has no images")
            names = part.class_names
            if names != first:
                differ = {c: (first.get(c), names.get(c)) for c in sorted(first.keys() | names.keys())
                          if first.get(c) != names.get(c)}
                raise InvalidArgumentError(
                    f"training datasets {str(datasets[0].path)!r} and {str(part.path)!r} name their classes "
                    f"differently (class id: (first name, second name) {differ}); expected the same catalog")
        self.datasets, self.seed = datasets, seed
        self.categories = datasets[0].categories
        self._images = ConcatDataset(datasets)  # one index over the datasets, in the order given
        self._epoch, self._order = -1, np.arange(0)

    def __len__(self) -> int:
        return len(self._images)

    def sample(self, index: int) -> tuple[Tensor, Target]:
        epoch, pos = divmod(index, len(self))
        if epoch != self._epoch:
            rng = np.random.default_rng([self.seed, epoch])
            self._epoch, self._order = epoch, rng.permutation(len(self))
        return self._images[int(self._order[pos])]

    def describe(self) -> dict[str, Any]:
        """The datasets' annotation files, image count and, when every image has one size, that
        ``image_size`` ([width, height], pixels: a learned perception warns on other sizes)."""
        paths = [str(part.path) for part in self.datasets]
        sizes = {(im.width, im.height) for part in self.datasets for im in part.annotations.images}
        described = {"kind": "dataset", "annotations": paths[0] if len(paths) == 1 else paths, "images": len(self)}
        return {**described, "image_size": list(sizes.pop())} if len(sizes) == 1 else described
