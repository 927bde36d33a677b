"""Tests for the perception interface (pilepick.perception.base)."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError
from pilepick.perception.base import perceived_from_masks


def test_subset_recomputes_the_occlusion_status_among_the_kept_instances():
    visible = np.zeros((3, 10, 10), bool)
    occluded = np.zeros((3, 10, 10), bool)
    visible[0, :4] = True  # 0 on top of 1, 1 on top of 2
    occluded[1, :4] = True
    visible[1, 4:7] = True
    occluded[2, 4:7] = True
    visible[2, 7:] = True
    full = perceived_from_masks(np.array([5, 6, 7]), np.array([0.9, 0.8, 0.7]), visible, occluded,
                                inter_threshold=0.2)
    assert full.status.occluders(1) == [0] and full.status.occluders(2) == [1]
    part = full.subset([2, 0])
    assert [i.class_id for i in part.instances] == [7, 5]
    expected = perceived_from_masks(np.array([7, 5]), np.array([0.7, 0.9]), visible[[2, 0]], occluded[[2, 0]],
                                    inter_threshold=0.2)
    assert part.status.to_dict() == expected.status.to_dict()
    assert part.status.inter_threshold == 0.2 and part.status.occluders(0) == []
    assert len(full.subset([]).instances) == 0
    with pytest.raises(InvalidArgumentError, match="indices"):
        full.subset([3])
