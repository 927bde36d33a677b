"""``pilepick eval``: score a trained segmenter, or any model's predictions file, on a dataset split
(mPQ, mSQ, mDQ, mAP, per class; detection recall by visible fraction, occluded-area ratio)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pilepick.cli.objects import add_objects_option, check_data_classes, load_objects_arg


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="score trained segmenter weights on a dataset (mPQ, mSQ, mDQ, mAP)")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--weights", type=Path, help="weights file (OUT/best.pt of pilepick train)")
    source.add_argument("--predictions", type=Path,
                        help="any model's predictions: a COCO results-style JSON list of {image_id, category_id, "
                             "score, visible_mask, occluded_mask (RLE)} (see pilepick.segment.results_file)")
    p.add_argument("--data", type=Path, required=True, help="dataset folder, split folder or annotations.json")
    p.add_argument("--split", default="test", help="split of a dataset folder with splits (default test)")
    p.add_argument("--variant", choices=("paper", "authors"), default="paper",
                   help="paper: visible-mask matching, SQ over bg/visible/occluded (default); "
                        "authors: the authors' code (amodal VOC-style matching, SQ over visible/occluded, "
                        "empty-vs-empty IoU 0.5, classes without ground truth left out of the means)")
    p.add_argument("--background", choices=("union-box", "own-boxes"), default="union-box",
                   help="paper variant's background region: the box around both masks (default) or each "
                        "mask's own box")
    p.add_argument("--settings", type=str, default=None,
                   help="the model's settings, KEY=VALUE,... as pilepick bench --perception relook:KEY=VALUE,... "
                        "takes them: score_threshold (PQ counts detections with at least this score; default: the "
                        "one stored with the weights, chosen on validation by pilepick train; 0.5 if none; 0.05 is "
                        "the authors' count of every detection; mAP uses every detection), precision fp32|bf16 "
                        "(the forward pass; default fp32; bf16 is faster on a CPU with AVX-512 bf16 / AMX), "
                        "proposals (RPN proposals an image the box head scores; default: the weights', 100 for the "
                        "shipped ones), occluded_bias (added to the occluded mask logit before each pixel's argmax; "
                        "default: the weights', 0); with --predictions, score_threshold only. E.g. "
                        "--settings proposals=200,score_threshold=0.3")
    p.add_argument("--save-predictions", type=Path, default=None,
                   help="with --weights: also write the model's detections as a predictions file")
    p.add_argument("--recall-stages", action="store_true",
                   help="with --weights: also where the objects are lost, by visible fraction: an RPN proposal, a "
                        "detection of the class at any score, at the score threshold (box IoU >= 0.5 with the "
                        "amodal box; pilepick.segment.recall_stages); read during the same pass")
    p.add_argument("--max-images", type=int, default=None, help="evaluate the first N images (default all)")
    add_objects_option(p, duplicates=False, help="the object set the data and weights are for: checks that the "
                                                 "dataset's classes are its classes (default: no check)")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: all cores)")
    p.add_argument("--json", action="store_true", help="print the scores as JSON (fractions in [0, 1])")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON scores to this file")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.set_defaults(func=run)


#: The relook settings ``pilepick eval --settings`` takes: those of ``pilepick bench --perception
#: relook:...`` that apply to scoring a model (the others need an observation's target).
EVAL_SETTINGS = ("score_threshold", "precision", "proposals", "occluded_bias")


def eval_settings(text: str | None, with_weights: bool) -> dict[str, object]:
    """``--settings`` as checked values (``{}`` when not given); a predictions file (``with_weights``
    False) takes ``score_threshold`` only.

    Raises:
        UnknownNameError: a key not in :data:`EVAL_SETTINGS`.
        InvalidArgumentError: a malformed list, a bad value, or a model setting without weights.
    """
    from pilepick.core.errors import InvalidArgumentError
    from pilepick.core.spec import parse_settings
    from pilepick.perception.registry import LEARNED_SETTINGS, check_learned_settings

    if text is None:
        return {}
    settings = parse_settings(text, {key: LEARNED_SETTINGS[key] for key in EVAL_SETTINGS}, "--settings")
    check_learned_settings(**settings)  # type: ignore[arg-type]
    model_only = sorted(set(settings) - {"score_threshold"})
    if model_only and not with_weights:
        raise InvalidArgumentError(f"--settings {model_only[0]} needs --weights (a predictions file's detections "
                                   "are already made)")
    return settings


def check_weights_name_data_classes(weights: Path, metadata: dict, dataset) -> None:  # dataset: PileDataset
    """CatalogMismatchError when the weights (their ``metadata``'s classes) and ``dataset`` name a
    class id differently, as ``pilepick bench`` checks the weights against its objects. Classes
    only one of them has are fine: a dataset of a few of the set's classes scores a model of all."""
    from pilepick.perception.learned import check_weights_classes
    from pilepick.segment.weights import weights_classes

    own = weights_classes(metadata)
    if own is not None:
        shared = {k: name for k, name in own.items() if k in dataset.class_names}
        check_weights_classes(weights, shared, dataset.class_names, f"the dataset {dataset.path}")


def run(args: argparse.Namespace) -> int:
    import torch

    from pilepick.core.io import atomic_write_bytes
    from pilepick.core.limits import available_cores
    from pilepick.data.dataset import PileDataset, split_if_any
    from pilepick.core.errors import InvalidArgumentError
    from pilepick.segment.breakdown import detection_breakdown
    from pilepick.segment.evaluation import DEFAULT_SCORE_THRESHOLD, score_predictions, stored_score_threshold
    from pilepick.segment.results_file import read_predictions, write_predictions

    torch.set_num_threads(args.threads or available_cores())  # at most the cores (pilepick.cli.check_bounds)
    if args.max_images is not None and args.max_images < 1:
        raise InvalidArgumentError(f"--max-images {args.max_images} must be >= 1")
    if args.save_predictions is not None and args.weights is None:
        raise InvalidArgumentError("--save-predictions needs --weights (a predictions file is already saved)")
    if args.recall_stages and args.weights is None:
        raise InvalidArgumentError("--recall-stages needs --weights (a predictions file holds no proposals)")
    recorder = None  # with --recall-stages: the model's proposals and detections, image by image
    settings = eval_settings(args.settings, with_weights=args.weights is not None)
    precision = str(settings.get("precision", "fp32"))
    if args.weights is not None:  # the weights first: a missing file says how to get one
        from pilepick.segment.evaluation import predict_dataset
        from pilepick.segment.weights import load_weights

        model, config, metadata = load_weights(args.weights)
        if "proposals" in settings:
            from pilepick.segment.factory import set_test_proposals

            set_test_proposals(model, settings["proposals"])  # type: ignore[arg-type]
        if "occluded_bias" in settings:
            from pilepick.segment.factory import set_occluded_bias

            set_occluded_bias(model, settings["occluded_bias"])  # type: ignore[arg-type]
        config = model.config
        if args.recall_stages:
            from pilepick.segment.recall_stages import StageRecorder

            recorder = StageRecorder(model).attach()
    with_depth = args.weights is not None and config.input == "rgbd"  # an RGB-D model reads the depth images
    dataset = PileDataset(args.data, split=split_if_any(args.data, args.split), with_depth=with_depth)
    count = len(dataset) if args.max_images is None else min(args.max_images, len(dataset))
    if args.objects is not None:
        check_data_classes(load_objects_arg(args), dataset.class_names, f"the dataset {dataset.path}")
    if args.weights is not None:
        check_weights_name_data_classes(args.weights, metadata, dataset)
    if args.weights is not None:
        threshold = settings.get("score_threshold", stored_score_threshold(metadata))
        images = predict_dataset(model, dataset, range(count), args.progress, precision)
        if args.save_predictions is not None:
            write_predictions(args.save_predictions, images, [int(dataset.annotations.images[k].id) for k in range(count)])
        source = {"weights": str(args.weights), "precision": precision, "proposals": config.rpn_post_nms_test,
                  "occluded_bias": config.occluded_logit_bias}
        model_name = config.variant
    else:
        threshold = settings.get("score_threshold", DEFAULT_SCORE_THRESHOLD)
        images = read_predictions(args.predictions, dataset, range(count))
        source, model_name = {"predictions": str(args.predictions)}, "predictions file"
    background = args.background.replace("-", "_")
    result = score_predictions(images, threshold, variant=args.variant, background=background)
    breakdown = detection_breakdown([(im.gt, [p for p in im.pred if p.score >= threshold]) for im in images],
                                    variant=args.variant)
    scores = result.overall.to_dict()
    for c in scores["classes"]:
        c["name"] = dataset.class_names.get(c["class_id"], str(c["class_id"]))
    report = {**source, "annotations": str(dataset.path), "score_threshold": threshold,
              "model": model_name, **scores, **breakdown.to_dict()}
    stages = None
    if recorder is not None:
        from pilepick.segment.recall_stages import recall_stages

        recorder.detach()
        stages = recall_stages([im.gt for im in images], recorder.images, threshold)
        report["recall_stages"] = stages.to_dict()
    text = json.dumps(report, indent=1)
    if args.out is not None:
        atomic_write_bytes(args.out, (text + "\n").encode("utf-8"))
    if args.json:
        print(text)
        return 0
    print(result.overall.table(dataset.class_names))
    print("\n" + breakdown.table())
    if stages is not None:
        print("\n" + stages.table())
    print(f"\n{model_name} on {count} images of {dataset.path} ({args.variant} PQ, score >= "
          f"{threshold}): mPQ {scores['mpq']:.3f}  mSQ {scores['msq']:.3f}  mDQ {scores['mdq']:.3f}  "
          f"mAP {scores['map']:.3f}  mSQ visible {scores['msq_visible']:.3f}  "
          f"mSQ occluded {scores['msq_occluded']:.3f}  VOC AP50 amodal (the paper's mAP) "
          f"{scores['voc_ap50_amodal']:.3f}")
    return 0
