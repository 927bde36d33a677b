"""The training loop: seeded, resumable, with periodic validation mPQ and a best checkpoint.

Its parts live beside it: the samples (:mod:`pilepick.segment.sources`), one optimisation step
and the SGD (:mod:`pilepick.segment.step`), the starting weights (:mod:`pilepick.segment.init_weights`,
:mod:`pilepick.segment.trunk`). This module holds the loop, its run record and its checkpoints.

Everything a run writes goes to one output folder (each file atomically)::

    OUT/train.json       the run's TrainConfig, model config and data description
    OUT/checkpoint.pt    model + optimizer state at the last saved iteration (for resuming)
    OUT/history.json     logged losses and validation scores
    OUT/best.pt          weights with the best validation mPQ so far (save_weights format)
    OUT/last.pt          weights at the end of training (save_weights format)

Determinism: the model's initial weights depend on ``seed``; iteration ``i`` trains on samples
``i * batch_size ...`` of a source whose order depends only on the seed (a new permutation per
epoch for a dataset on disk; the stream index for synthesis on the fly), flips them (and
with ``color_jitter`` changes their colours) with draws seeded by ``(seed, sample index)``
and reseeds torch's RNG (RPN / RoI sampling) with ``(seed, i)``. So a run resumed from its
checkpoint ends with the same weights as one that was never interrupted, given the same number
of threads.

Schedule (authors' code): linear warm-up, then lr x0.1 at 2/3 and 8/9 of the iterations.
"""

from __future__ import annotations

import io
import json
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import torch
from torch import Tensor
from tqdm import tqdm

from pilepick.core.io import atomic_write_bytes
from pilepick.data.dataset import PileDataset, Target, hflip, jitter_color, keep_seen
from pilepick.core.errors import CorruptFileError, InvalidArgumentError
from pilepick.core.checks import check_positive_int, check_threshold
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.evaluation import THRESHOLD_GRID, choose_score_threshold, predict_dataset, score_predictions
from pilepick.segment.factory import build_segmenter
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.precision import check_precision, default_precision
from pilepick.segment.init_weights import load_init
from pilepick.segment.sources import TrainSource
from pilepick.segment.step import SGDConfig, make_sgd, train_step, warmup_factor
from pilepick.segment.trunk import load_trunk
from pilepick.segment.weights import describe_load_error, save_weights

__all__ = ["TrainConfig", "TrainResult", "lr_at", "record_classes", "train"]

CHECKPOINT_FORMAT = "pilepick-train-checkpoint"
CHECKPOINT_FILE, BEST_FILE, LAST_FILE = "checkpoint.pt", "best.pt", "last.pt"
CONFIG_FILE, HISTORY_FILE = "train.json", "history.json"


@dataclass(frozen=True)
class TrainConfig:
    """How to train (the model's structure is its :class:`SegmenterConfig`).

    Attributes:
        iters: optimizer steps.
        batch_size: images per step.
        seed: seeds the initial weights, the data order, the flips and the RoI sampling.
        sgd: optimizer settings (lr, momentum, weight decay, warm-up, clipping).
        lr_steps: fractions of ``iters`` at which lr is multiplied by 0.1 (authors: 2/3, 8/9).
        flip: random horizontal flips (p = 0.5).
        color_jitter: strength of random brightness, contrast and saturation changes of each
            training image (:func:`~pilepick.data.dataset.jitter_color`: factors in
            ``[1 / (1 + s), 1 + s]``, drawn per ``(seed, sample index)``); 0 (default) for none.
        min_visible_pixels: train on the objects with at least this many visible pixels
            (:func:`~pilepick.data.dataset.keep_seen`); 0 (default, the paper's) keeps every
            object with an amodal mask, 1 drops the wholly hidden ones, which the paper's PQ
            never matches and which leave nothing in the image to detect.
        val_every: validate every this many iterations (and at the end); 0 = only at the end.
        val_images: validate on the first this many validation images (None = all).
        score_thresholds: validation scores PQ at each of these thresholds and keeps the best
            (stored with the weights as ``score_threshold``).
        checkpoint_every: write ``checkpoint.pt`` every this many iterations (and at the end).
        log_every: record mean losses in the history every this many iterations.
        precision: ``"fp32"`` or ``"bf16"`` (autocast of the forward pass); None picks
            :func:`~pilepick.segment.precision.default_precision` of the device when training
            starts (bf16 where the hardware supports it), and the run records the choice.
    """

    iters: int = 5000
    batch_size: int = 2
    seed: int = 0
    sgd: SGDConfig = field(default_factory=SGDConfig)
    lr_steps: tuple[float, ...] = (2 / 3, 8 / 9)
    flip: bool = True
    color_jitter: float = 0.0
    min_visible_pixels: int = 0
    val_every: int = 500
    val_images: int | None = None
    score_thresholds: tuple[float, ...] = THRESHOLD_GRID
    checkpoint_every: int = 100
    log_every: int = 10
    precision: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "lr_steps", tuple(self.lr_steps))
        object.__setattr__(self, "score_thresholds", tuple(self.score_thresholds))
        for name in ("iters", "batch_size", "checkpoint_every", "log_every"):
            check_positive_int(name, getattr(self, name))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidArgumentError(f"seed must be an int >= 0, got {self.seed!r}")
        if not isinstance(self.val_every, int) or self.val_every < 0:
            raise InvalidArgumentError(f"val_every must be an int >= 0, got {self.val_every!r}")
        if self.val_images is not None and self.val_images < 1:
            raise InvalidArgumentError(f"val_images must be >= 1 or None, got {self.val_images}")
        if not all(0.0 < s < 1.0 for s in self.lr_steps):
            raise InvalidArgumentError(f"lr_steps {self.lr_steps} must be fractions in (0, 1)")
        if self.precision is not None:
            check_precision(self.precision)
        check_threshold("color_jitter", self.color_jitter)
        if isinstance(self.min_visible_pixels, bool) or not isinstance(self.min_visible_pixels, int) \
                or self.min_visible_pixels < 0:
            raise InvalidArgumentError(f"min_visible_pixels must be an int >= 0, got {self.min_visible_pixels!r}")
        if not self.score_thresholds or not all(0.0 <= t <= 1.0 for t in self.score_thresholds):
            raise InvalidArgumentError(f"score_thresholds {self.score_thresholds} must be values in [0, 1]")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict."""
        data = asdict(self)
        data["lr_steps"] = list(self.lr_steps)
        data["score_thresholds"] = list(self.score_thresholds)
        return data


@dataclass(frozen=True)
class TrainResult:
    """What a run produced.

    Attributes:
        out: the output folder.
        iterations: iterations trained in total (including those before a resume).
        best_iteration: iteration of ``best.pt`` (the last one when there is no validation).
        best_val: validation summary of ``best.pt`` (mpq, msq, ...), None without validation.
        history: the logged entries (``{"iter", "lr", losses...}`` and ``{"iter", "val": {...}}``).
        wall_time: seconds spent in this call (s).
        train_seconds: seconds spent training the run in all, over every call that resumed it
            (s, to 0.1 s; from the checkpoints, so time after a run's last checkpoint before a stop
            is not counted). Also in ``last.pt``'s metadata as ``train_seconds``.
    """

    out: Path
    iterations: int
    best_iteration: int
    best_val: dict[str, Any] | None
    history: list[dict[str, Any]]
    wall_time: float
    train_seconds: float

    @property
    def best_path(self) -> Path:
        return self.out / BEST_FILE

    @property
    def last_path(self) -> Path:
        return self.out / LAST_FILE


def lr_at(iteration: int, config: TrainConfig) -> float:
    """Learning rate of 0-based ``iteration``: warm-up, then x0.1 per passed ``lr_steps``."""
    drops = sum(iteration >= round(s * config.iters) for s in config.lr_steps)
    return config.sgd.lr * warmup_factor(iteration, config.sgd.warmup_iters) * 0.1 ** drops


def _flip_drawn(seed: int, index: int) -> bool:
    return bool(np.random.default_rng([seed, index, 7]).random() < 0.5)


def _batch(source: TrainSource, config: TrainConfig, iteration: int) -> tuple[list[Tensor], list[Target]]:
    images, targets = [], []
    for index in range(iteration * config.batch_size, (iteration + 1) * config.batch_size):
        image, target = source.sample(index)
        target = keep_seen(target, config.min_visible_pixels)
        if config.flip and _flip_drawn(config.seed, index):
            image, target = hflip(image, target)
        if config.color_jitter:
            image = jitter_color(image, config.color_jitter, np.random.default_rng([config.seed, index, 11]))
        images.append(image)
        targets.append(target)
    return images, targets


def _run_record(config: TrainConfig, model_config: SegmenterConfig, source: TrainSource,
                val: PileDataset | None, init: dict[str, Any] | None) -> dict[str, Any]:
    return {"train_config": config.to_dict(), "model_config": model_config.to_dict(),
            "classes": {str(c.id): c.name for c in source.categories},
            "data": source.describe(),
            "val": None if val is None else {"annotations": str(val.path), "images": len(val)},
            "init": init}


def record_classes(record: dict[str, Any]) -> dict[int, str]:
    """The training data's ``{class id: name}``, as the run record holds them."""
    return {int(k): v for k, v in record["classes"].items()}


def train(out: Path | str, model_config: SegmenterConfig, config: TrainConfig, source: TrainSource,
          val: PileDataset | None = None, *, init: Path | str | None = None,
          init_trunk: Path | str | None = None, resume: bool = False, overwrite: bool = False,
          progress: bool = True, device: str = "cpu") -> TrainResult:
    """Train a model from scratch or from ``init`` weights (or resume the run in ``out``); see the
    module docstring.

    Args:
        out: output folder.
        model_config: the model to build; its ``num_classes`` must cover the source's ids.
        config: the schedule and bookkeeping.
        source: training samples (:class:`DatasetSource` or a
            :class:`~pilepick.data.dataset.SyntheticPileDataset`), with ``model_config.input_channels``
            channels (an RGB-D model needs a ``PileDataset(..., with_depth=True)``).
        val: validation images; without them ``best.pt`` is the final model.
        init: weights file (:func:`~pilepick.segment.weights.save_weights` format, same model
            config but for ``num_classes``, whose class-specific layers then start from the seeded
            initialisation) to start from instead of the seeded initialisation: fine-tuning, or more
            iterations for a finished run (a new schedule, warm-up included); RGB weights also start
            an RGB-D model (conv1's depth column starts at zero). Recorded, with its sha256, in
            ``train.json`` and the weights' metadata.
        init_trunk: weights file (any variant and classes, the same trunk settings) whose
            conv1 .. res5 start the model, the RPN and heads keeping the seeded initialisation
            (:func:`~pilepick.segment.trunk.load_trunk`; the paper's ImageNet start). Recorded as
            ``{"trunk": ...}`` like ``init``, which it excludes.
        resume: continue from ``out/checkpoint.pt`` (which must come from the same run
            settings); a folder without one is refused (drop ``resume`` to start a run).
        overwrite: allow starting from scratch in a folder that already holds a run.
        progress: show a tqdm bar with the losses and the last validation mPQ.
        device: torch device to train on (``"cpu"``, ``"cuda"``); files are written for the CPU.

    Warns (UserWarning) once when the warm-up is longer than the run: the learning rate then never
    reaches ``config.sgd.lr``.

    Raises:
        InvalidArgumentError: classes outside the model's, images of other channels than the model's
            input, a folder holding another run (without
            ``resume`` / ``overwrite``), ``resume`` without a checkpoint, or a checkpoint of different
            settings.
        CorruptFileError: an unreadable checkpoint or ``init`` file.
        AssetFileError: a missing ``init`` file.
    """
    out = Path(out)
    _check_device(device)
    if resume:
        _check_resumable(out)
    _warn_short_run(config)
    if config.precision is None:
        config = replace(config, precision=default_precision(device))
    max_id = max((c.id for c in source.categories), default=0)
    if max_id > model_config.num_classes:
        raise InvalidArgumentError(
            f"the training data has class id {max_id}, but the model has {model_config.num_classes} classes")
    model = build_segmenter(model_config, seed=config.seed)  # OcclusionMaskRCNN, or the stock peer
    _check_input(source, model_config)
    if init is not None and init_trunk is not None:
        raise InvalidArgumentError("give initial weights (--init) or a trunk (--init-trunk), not both")
    init_record = None if init is None else load_init(model, model_config, Path(init), config.seed)
    if init_trunk is not None:
        init_record = {"trunk": load_trunk(model, model_config, init_trunk)}
    record = _run_record(config, model_config, source, val, init_record)
    model = model.to(device)
    optimizer = make_sgd(model, config.sgd)
    state = {"iteration": 0, "history": [], "best": None, "seconds": 0.0}
    if (out / CHECKPOINT_FILE).is_file() and resume:
        state = _load_checkpoint(out, record, model, optimizer)
    elif (out / CONFIG_FILE).is_file() and not overwrite and not resume:
        raise InvalidArgumentError(
            f"{str(out)!r} already holds a training run; pass resume (--resume) to continue it "
            "or overwrite (--overwrite) to start again")
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / CONFIG_FILE, record)
    return _loop(out, model, optimizer, config, source, val, state, record, progress, device)


def _check_resumable(out: Path) -> None:
    """InvalidArgumentError unless ``out`` holds a checkpoint to resume from."""
    if (out / CHECKPOINT_FILE).is_file():
        return
    why = ("its run was stopped before its first checkpoint: start it again with overwrite (--overwrite)"
           if (out / CONFIG_FILE).is_file() else "no run was started there: drop resume (--resume) to start one")
    raise InvalidArgumentError(f"cannot resume {str(out)!r}: it holds no {CHECKPOINT_FILE}; {why}")


def _warn_short_run(config: TrainConfig) -> None:
    """Warn when the warm-up outlasts the run (e.g. a short fine-tune with the default warm-up):
    the learning rate ramps up the whole run and ends below ``lr``."""
    warmup, iters = config.sgd.warmup_iters, config.iters
    if warmup > iters:
        peak = config.sgd.lr * warmup_factor(iters - 1, warmup)
        warnings.warn(f"the warm-up ({warmup} iterations) is longer than the run ({iters} iterations): the learning "
                      f"rate only reaches {peak:.3g} of its {config.sgd.lr:g}; give a warm-up below the iterations "
                      "(--warmup), e.g. a tenth of them", UserWarning, stacklevel=3)


def _check_input(source: TrainSource, model_config: SegmenterConfig) -> None:
    """InvalidArgumentError unless the source's images have the model's input channels."""
    channels = int(source.sample(0)[0].shape[0])
    if channels != model_config.input_channels:
        need = ("RGB-D images (a PileDataset with with_depth=True, of a dataset with depth images)"
                if model_config.input == "rgbd" else "RGB images")
        raise InvalidArgumentError(
            f"the training data gives {channels}-channel images, but the model's input {model_config.input!r} takes "
            f"{model_config.input_channels}: it needs {need}")


def _loop(out: Path, model: OcclusionMaskRCNN, optimizer: torch.optim.Optimizer, config: TrainConfig,
          source: TrainSource, val: PileDataset | None, state: dict[str, Any], record: dict[str, Any],
          progress: bool, device: str) -> TrainResult:
    t0 = time.perf_counter()
    before = float(state["seconds"])  # seconds of the calls before a resume

    def seconds() -> float:
        return before + time.perf_counter() - t0

    start = int(state["iteration"])
    history: list[dict[str, Any]] = state["history"]
    best: dict[str, Any] | None = state["best"]
    window: list[dict[str, float]] = []
    bar = tqdm(range(start, config.iters), initial=start, total=config.iters, desc="train", unit="it",
               disable=not progress, dynamic_ncols=True)
    for it in bar:
        images, targets = _batch(source, config, it)
        images, targets = _to_device(images, targets, device)
        torch.manual_seed(int(np.random.SeedSequence([config.seed, it]).generate_state(1)[0]))
        lr = lr_at(it, config)
        window.append(train_step(model, optimizer, images, targets, lr=lr, clip_norm=config.sgd.clip_norm,
                                 precision=config.precision or "fp32"))
        done = it + 1
        if done % config.log_every == 0 or done == config.iters:
            entry = {"iter": done, "lr": lr, **{k: float(np.mean([w[k] for w in window])) for k in window[0]}}
            history.append(entry)
            window = []
            bar.set_postfix(loss=f"{entry['loss']:.3f}", mask=f"{entry.get('loss_mask', 0.0):.3f}",
                            val_mpq="-" if best is None else f"{best['val']['mpq']:.3f}")
        validate = val is not None and (done == config.iters or (config.val_every and done % config.val_every == 0))
        if validate:
            best = _validate(out, model, config, val, done, history, best, record)
        if done % config.checkpoint_every == 0 or done == config.iters:
            _save_checkpoint(out, model, optimizer, done, history, best, seconds())
    bar.close()
    final = history[-1]["val"] if history and history[-1].get("iter") == config.iters and "val" in history[-1] else None
    total = round(seconds(), 1)
    metadata = {**_metadata(record, config.iters, final), "train_seconds": total}
    save_weights(out / LAST_FILE, model, metadata=metadata, classes=record_classes(record))
    if val is None:
        save_weights(out / BEST_FILE, model, metadata=metadata, classes=record_classes(record))
        best_iteration, best_val = config.iters, None
    else:
        assert best is not None
        best_iteration, best_val = best["iter"], best["val"]
    return TrainResult(out=out, iterations=config.iters, best_iteration=best_iteration, best_val=best_val,
                       history=history, wall_time=time.perf_counter() - t0, train_seconds=total)


def _check_device(device: str) -> None:
    try:
        kind = torch.device(device).type
    except (RuntimeError, TypeError):
        raise InvalidArgumentError(f"unknown torch device {device!r}; expected 'cpu' or 'cuda'") from None
    if kind == "cuda" and not torch.cuda.is_available():
        raise InvalidArgumentError(f"device {device!r} asked for, but torch sees no CUDA device")


def _to_device(images: list[Tensor], targets: list[Target], device: str) -> tuple[list[Tensor], list[Target]]:
    if device == "cpu":
        return images, targets
    return ([i.to(device) for i in images],
            [{k: v.to(device) if isinstance(v, Tensor) else v for k, v in t.items()} for t in targets])


def _validate(out: Path, model: OcclusionMaskRCNN, config: TrainConfig, val: PileDataset, done: int,
              history: list[dict[str, Any]], best: dict[str, Any] | None, record: dict[str, Any]
              ) -> dict[str, Any]:
    count = len(val) if config.val_images is None else min(config.val_images, len(val))
    images = predict_dataset(model, val, range(count))
    threshold, _ = choose_score_threshold(images, config.score_thresholds)
    result = score_predictions(images, threshold)
    summary = {k: v for k, v in result.overall.to_dict().items() if k != "classes"}
    summary["score_threshold"] = threshold
    history.append({"iter": done, "val": summary})
    if best is None or summary["mpq"] > best["val"]["mpq"]:
        best = {"iter": done, "val": summary}
        save_weights(out / BEST_FILE, model, metadata=_metadata(record, done, summary), classes=record_classes(record))
    return best


def _metadata(record: dict[str, Any], iteration: int, val: dict[str, Any] | None) -> dict[str, Any]:
    return {"iteration": iteration, "val": val, "score_threshold": None if val is None else val["score_threshold"],
            "train_config": record["train_config"], "data": record["data"], "val_data": record["val"],
            "init": record["init"]}


def _save_checkpoint(out: Path, model: OcclusionMaskRCNN, optimizer: torch.optim.Optimizer, iteration: int,
                     history: list[dict[str, Any]], best: dict[str, Any] | None, seconds: float = 0.0) -> None:
    """Write the checkpoint (``seconds``: training time of the run so far, s) and the history."""
    payload = {"format": CHECKPOINT_FORMAT, "iteration": iteration, "model": model.state_dict(),
               "optimizer": optimizer.state_dict(), "history_json": json.dumps(history),
               "best_json": json.dumps(best), "seconds": float(seconds)}
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(out / CHECKPOINT_FILE, buffer.getvalue())
    _write_json(out / HISTORY_FILE, history)


def _load_checkpoint(out: Path, record: dict[str, Any], model: OcclusionMaskRCNN,
                     optimizer: torch.optim.Optimizer) -> dict[str, Any]:
    saved_path, path = out / CONFIG_FILE, out / CHECKPOINT_FILE
    try:
        saved = json.loads(saved_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise CorruptFileError(f"run file {str(saved_path)!r} cannot be read: {err}") from None
    if isinstance(saved, dict):  # a run recorded before a config field existed has that field's default
        saved["model_config"] = _with_config_defaults(saved.get("model_config"))
        if isinstance(saved.get("train_config"), dict):
            saved["train_config"] = {**TrainConfig().to_dict(), **saved["train_config"]}
    if saved != json.loads(json.dumps(record)):
        changed = sorted(k for k in record if saved.get(k) != json.loads(json.dumps(record[k])))
        raise InvalidArgumentError(
            f"cannot resume {str(out)!r}: its run differs in {changed}; use the same settings, "
            "or a new --out folder")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        if payload.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"format {payload.get('format')!r}, expected {CHECKPOINT_FORMAT!r}")
        model.load_state_dict(payload["model"])
        optimizer.load_state_dict(payload["optimizer"])
        state = {"iteration": int(payload["iteration"]), "history": json.loads(payload["history_json"]),
                 "best": json.loads(payload["best_json"]),
                 "seconds": float(payload.get("seconds", 0.0))}  # (a checkpoint before it was recorded: 0)
    except Exception as err:  # torch.load and load_state_dict raise many types
        raise CorruptFileError(f"checkpoint {str(path)!r} cannot be resumed: {describe_load_error(err)}") from None
    if not 0 <= state["iteration"] <= record["train_config"]["iters"]:
        raise CorruptFileError(f"checkpoint {str(path)!r} is at iteration {state['iteration']}, beyond the run")
    return state


def _with_config_defaults(data: Any) -> Any:
    """A recorded model config with every field (the defaults for those it lacks); as-is when invalid."""
    try:
        return SegmenterConfig.from_dict(data).to_dict()
    except (InvalidArgumentError, TypeError):
        return data


def _write_json(path: Path, data: Any) -> None:
    atomic_write_bytes(path, json.dumps(data, indent=1).encode("utf-8"))
