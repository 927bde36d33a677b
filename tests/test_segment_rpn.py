"""The RPN's shortened NMS gives torchvision's proposals; mask targets and the mask argmax match their references."""

from __future__ import annotations

import pytest
import torch
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.rpn import RegionProposalNetwork
from torchvision.ops import nms

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.masks import NUM_MASK_CLASSES, channel_argmax, mask_targets
from pilepick.segment.roi_pool import roi_align_separable
from pilepick.segment.rpn import ProposalNetwork, RPNHiddenHead, top_nms


def random_boxes(n: int, seed: int, size: float = 100.0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    xy = torch.rand(n, 2, generator=g) * size
    wh = 2.0 + torch.rand(n, 2, generator=g) * size / 3
    return torch.cat([xy, xy + wh], dim=1), torch.rand(n, generator=g)


@pytest.mark.parametrize("max_keep", [1, 7, 50, 400])
@pytest.mark.parametrize("threshold", [0.3, 0.7])
def test_top_nms_is_the_head_of_torchvisions_nms(max_keep: int, threshold: float) -> None:
    boxes, scores = random_boxes(600, seed=max_keep)
    full = nms(boxes, scores, threshold)
    got = top_nms(boxes, scores, threshold, max_keep)
    assert got.dtype == torch.int64
    assert torch.equal(got, full[:max_keep])


def test_top_nms_returns_all_kept_when_fewer_than_asked() -> None:
    boxes, scores = random_boxes(40, seed=1, size=20.0)  # crowded: NMS keeps few
    full = nms(boxes, scores, 0.5)
    assert len(full) < 40
    assert torch.equal(top_nms(boxes, scores, 0.5, 40), full)
    assert torch.equal(top_nms(boxes, scores, 0.5, 1000), full)


def test_top_nms_ties_keep_input_order_as_torchvision() -> None:
    boxes, _ = random_boxes(300, seed=2)
    scores = torch.round(torch.rand(300, generator=torch.Generator().manual_seed(3)) * 8) / 8  # 9 values
    assert torch.equal(top_nms(boxes, scores, 0.7, 60), nms(boxes, scores, 0.7)[:60])


def test_top_nms_takes_bfloat16_as_torchvisions_autocast_does() -> None:
    boxes, scores = random_boxes(200, seed=4)
    b16, s16 = boxes.bfloat16(), scores.bfloat16()
    expected = nms(b16.float(), s16.float(), 0.7)[:30]
    assert torch.equal(top_nms(b16, s16, 0.7, 30), expected)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_top_nms_rejects_a_bad_count(bad: object) -> None:
    boxes, scores = random_boxes(10, seed=5)
    with pytest.raises(InvalidArgumentError, match="max_keep"):
        top_nms(boxes, scores, 0.5, bad)  # type: ignore[arg-type]


def _rpn(cls: type[RegionProposalNetwork], pre: int, post: int) -> RegionProposalNetwork:
    anchors = AnchorGenerator(sizes=((16, 32, 64),), aspect_ratios=((0.5, 1.0, 2.0),))
    return cls(anchors, RPNHiddenHead(8, 8, 9), 0.7, 0.3, 256, 0.5,
               {"training": pre, "testing": pre}, {"training": post, "testing": post}, 0.7)


@pytest.mark.parametrize("pre, post", [(2000, 500), (300, 100), (50, 200)])
def test_proposal_network_filters_as_torchvision(pre: int, post: int) -> None:
    g = torch.Generator().manual_seed(pre)
    num_images, anchors = 2, 1200
    xy = torch.rand(num_images, anchors, 2, generator=g) * 300 - 20  # some boxes leave the image
    wh = torch.rand(num_images, anchors, 2, generator=g) * 90
    proposals = torch.cat([xy, xy + wh], dim=2)
    objectness = torch.randn(num_images * anchors, 1, generator=g) * 3
    shapes = [(240, 320), (200, 260)]
    ours = _rpn(ProposalNetwork, pre, post).filter_proposals(proposals, objectness, shapes, [anchors])
    ref = _rpn(RegionProposalNetwork, pre, post).filter_proposals(proposals, objectness, shapes, [anchors])
    for got, expected in zip(ours, ref):
        assert [len(t) for t in got] == [len(t) for t in expected]
        for a, b in zip(got, expected):
            assert torch.equal(a, b)
    assert max(len(b) for b in ours[0]) <= post


def test_proposal_network_takes_one_level() -> None:
    rpn = _rpn(ProposalNetwork, 100, 10)
    with pytest.raises(InvalidArgumentError, match="one feature level"):
        rpn.filter_proposals(torch.zeros(1, 20, 4), torch.zeros(20, 1), [(50, 50)], [10, 10])


def test_mask_targets_of_rois_on_several_gts_match_the_separable_roi_align() -> None:
    g = torch.Generator().manual_seed(0)
    labels = torch.randint(0, NUM_MASK_CLASSES, (3, 40, 50), generator=g, dtype=torch.uint8)
    labels[1, 10:30, 5:25] = 2  # a block: its RoI's target is mostly occluded
    xy = torch.rand(9, 2, generator=g) * 30
    boxes = torch.cat([xy, xy + 3 + torch.rand(9, 2, generator=g) * 25], dim=1)
    matched = torch.tensor([2, 0, 1, 1, 2, 0, 0, 1, 2])  # interleaved: targets follow the RoI order
    got = mask_targets(labels, boxes, matched, 6)
    one_hot = torch.stack([labels == c for c in range(NUM_MASK_CLASSES)], dim=1).float()
    expected = torch.cat([
        roi_align_separable(one_hot[int(m)][None], [box[None]], 6, 1.0, 0) for box, m in zip(boxes, matched)
    ]).argmax(dim=1)
    assert got.shape == (9, 6, 6)
    assert torch.equal(got, expected)


@pytest.mark.parametrize("shape, dim", [((3, 9, 11), 0), ((5, 3, 4, 4), 1), ((2, 3, 6), 1)])
def test_channel_argmax_is_torch_argmax_with_ties(shape: tuple[int, ...], dim: int) -> None:
    g = torch.Generator().manual_seed(len(shape))
    x = torch.randint(0, 3, shape, generator=g).float()  # many ties: the first index wins
    got = channel_argmax(x, dim)
    assert got.dtype == torch.int64
    assert torch.equal(got, x.argmax(dim=dim))
