"""Instance occlusion segmentation: Mask R-CNN (softmax / softmax_x2 / relook), its training and its metric.

Each name has one home; import it from there:

* :mod:`pilepick.segment.config`: :class:`SegmenterConfig` (CPU default and paper presets).
* :mod:`pilepick.segment.model`: :class:`OcclusionMaskRCNN`, :func:`build_model`, :func:`predict_image`.
* :mod:`pilepick.segment.weights`: :func:`save_weights`, :func:`load_weights`.
* :mod:`pilepick.segment.trainer`: :func:`train`, :class:`TrainConfig` (the loop and its checkpoints);
  :mod:`pilepick.segment.sources` (training samples), :mod:`pilepick.segment.step` (one SGD step),
  :mod:`pilepick.segment.init_weights` (fine-tune / widen / RGB-D starts), :mod:`pilepick.segment.trunk`.
* :mod:`pilepick.segment.metrics`: the PQ evaluator over background / visible / occluded masks;
  :mod:`pilepick.segment.matching` (one image's matching), :mod:`pilepick.segment.scores` (the
  result types), :mod:`pilepick.segment.mask_ap` (mask AP).
* :mod:`pilepick.segment.evaluation`: run a model on a dataset and score it.
"""
