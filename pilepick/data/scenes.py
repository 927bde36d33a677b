"""Ground truth of a simulated view -> records of the on-disk format (:mod:`pilepick.data.records`).

Annotation ids of an image are ``first_id + instance position`` (unique across a file when each
image's ``first_id`` follows the previous image's ids), so ``occluded_by`` and ``rests_on`` refer to
annotations of the same image.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from pilepick.assets import ObjectModel
from pilepick.core.io import write_depth, write_rgb
from pilepick.data.annotations import write_annotations
from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.sim.ground_truth import GroundTruth


def categories_of(objects: Iterable[ObjectModel]) -> list[Category]:
    """COCO categories, one per distinct class, sorted by class id."""
    unique = {o.class_id: o.name for o in objects}
    return [Category(id=cid, name=name) for cid, name in sorted(unique.items())]


def truth_to_record(gt: GroundTruth, file_name: str, depth_file: str | None = None,
                    image_id: int | None = None, extra: dict | None = None, first_id: int = 1) -> ImageRecord:
    """One :class:`ImageRecord` of a view, with every instance whose silhouette is in the image.

    Args:
        first_id: Annotation id of the first instance; instance ``pos`` gets ``first_id + pos``.
    """
    instances = []
    for pos, inst in enumerate(gt.instances):
        if not inst.amodal.any():
            continue  # outside the camera's view
        instances.append(InstanceRecord(
            inst.class_id, inst.visible, inst.occluded, id=first_id + pos,
            occluded_by=[first_id + j for j in gt.occlusion.occluders(pos)],
            extra={"instance": inst.index, "pose": [float(v) for v in inst.pose],
                   "rests_on": [first_id + j for j in gt.support.supporters(pos)],
                   "on_container": bool(gt.support.on_container[pos])},
        ))
    h, w = gt.depth.shape
    return ImageRecord(file_name=file_name, width=w, height=h, instances=instances, id=image_id,
                       depth_file=depth_file, extra={"camera": gt.camera.to_dict(), **(extra or {})})


def write_scene(out_dir: Path | str, gt: GroundTruth, objects: Iterable[ObjectModel],
                extra: dict | None = None) -> Path:
    """Write ``rgb.png``, ``depth.png`` and ``annotations.json`` of one view into ``out_dir``.

    Returns:
        The annotation file's path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_rgb(out / "rgb.png", gt.rgb)
    write_depth(out / "depth.png", gt.depth)
    record = truth_to_record(gt, "rgb.png", "depth.png", image_id=1, extra=extra)
    path = out / "annotations.json"
    write_annotations(path, AnnotationSet(images=[record], categories=categories_of(objects),
                                          info={"description": "pilepick scene"}, root=out))
    return path
