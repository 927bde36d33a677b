"""Gymnasium wrappers of ``PilePick-v0``: an image observation for CNN policies, and episode videos.

* :class:`ImageObservation`: the observation as one ``(H, W, C) uint8`` image (RGB, depth scaled
  to 0-255 over :data:`DEPTH_RANGE`, bin mask), what Stable-Baselines3's ``CnnPolicy`` and
  ``MultiInputPolicy`` read with their CNN extractor (the default observation's float depth and
  ``bin_mask`` would be flattened into a 35M-parameter MLP).
* :class:`RecordEpisodeVideo`: writes every frame of the arm's motion (``render_mode=
  "rgb_array_list"``) of each episode to a video file. Gymnasium's ``RecordVideo`` keeps only
  the last frame of each list, so a 5-pick episode would give a 6-frame video.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.core.io import atomic_write_bytes

__all__ = ["DEPTH_RANGE", "ImageObservation", "RecordEpisodeVideo", "encode_video", "scale_depth"]

#: (near, far) metres that :class:`ImageObservation` maps to 0 and 255. The top camera is 1.0 m
#: above the floor: the source bin's floor is at 0.97 m, its rim at 0.85 m, a tall pile's top
#: at about 0.7 m; 0.6-1.1 m holds all of them at about 2 mm per level.
DEPTH_RANGE = (0.6, 1.1)
TARGET_MODES = ("key", "channel")
VIDEO_SUFFIXES = (".mp4", ".gif")


def scale_depth(depth: np.ndarray, depth_range: tuple[float, float] = DEPTH_RANGE) -> np.ndarray:
    """``depth`` (metres, any shape) as uint8: ``near`` -> 0, ``far`` -> 255, linear, clipped
    (0 m, no depth, reads as ``near``)."""
    near, far = depth_range
    scaled = (np.asarray(depth, np.float32) - near) * (255.0 / (far - near))
    return np.rint(np.clip(scaled, 0.0, 255.0)).astype(np.uint8)


class ImageObservation(gym.ObservationWrapper):
    """The observation as an ``(H, W, C) uint8`` image for CNN policies.

    Channels: 0-2 RGB; 3 depth (:func:`scale_depth` over ``depth_range``: 0 at ``near``, 255 at
    ``far``, metres, linear); 4 the bin mask (255 on the source bin's floor, else 0). With
    ``target="key"`` (default) the observation is ``{"image": (H, W, 5) uint8, "target": class id}``
    (a ``Dict``, for SB3's ``MultiInputPolicy``: NatureCNN on the image, the target one-hot);
    with ``target="channel"`` it is one ``(H, W, 6) uint8`` image whose channel 5 holds the
    target's class id everywhere (for ``CnnPolicy``, which takes a single image; ids up to 255).
    SB3 moves the channels first itself (``VecTransposeImage``). The action space is the env's.

    Images need at least 36 x 36 pixels for SB3's NatureCNN.
    """

    def __init__(self, env: gym.Env, depth_range: tuple[float, float] = DEPTH_RANGE, target: str = "key") -> None:
        super().__init__(env)
        if target not in TARGET_MODES:
            raise UnknownNameError(f"unknown target mode {target!r}; expected one of {TARGET_MODES}")
        near, far = _check_depth_range(depth_range)
        self.depth_range = (near, far)
        self.target_mode = target
        inner = env.observation_space
        if not isinstance(inner, spaces.Dict) or not {"rgb", "depth", "target", "bin_mask"} <= set(inner.spaces):
            raise InvalidArgumentError("ImageObservation wraps PilePick-v0 (a Dict observation with rgb, depth, target "
                                       f"and bin_mask), got {inner}")
        height, width = inner["rgb"].shape[:2]
        num_classes = int(inner["target"].n)
        if target == "key":
            self.observation_space = spaces.Dict({
                "image": spaces.Box(0, 255, (height, width, 5), np.uint8),
                "target": spaces.Discrete(num_classes),
            })
        else:
            if num_classes > 256:
                raise InvalidArgumentError(f"target='channel' holds class ids in a uint8 channel; this set has ids up "
                                           f"to {num_classes - 1} (use target='key')")
            self.observation_space = spaces.Box(0, 255, (height, width, 6), np.uint8)

    def observation(self, observation: dict) -> dict | np.ndarray:
        planes = [observation["rgb"], scale_depth(observation["depth"], self.depth_range),
                  (np.asarray(observation["bin_mask"]) != 0).astype(np.uint8)[..., None] * np.uint8(255)]
        if self.target_mode == "key":
            return {"image": np.concatenate(planes, axis=2), "target": observation["target"]}
        target = np.full(planes[0].shape[:2] + (1,), int(observation["target"]), np.uint8)
        return np.concatenate([*planes, target], axis=2)


def _check_depth_range(depth_range: Any) -> tuple[float, float]:
    try:
        near, far = (float(v) for v in depth_range)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"depth_range must be (near, far) in metres, got {depth_range!r}") from None
    if not (np.isfinite(near) and np.isfinite(far) and 0.0 <= near < far):
        raise InvalidArgumentError(f"depth_range must be finite metres with 0 <= near < far, got {depth_range!r}")
    return near, far


@dataclass(frozen=True)
class _Video:
    path: Path
    frames: int


class RecordEpisodeVideo(gym.Wrapper):
    """Write every frame of each episode, the arm's motion included, to ``folder``.

    The env must have ``render_mode="rgb_array_list"`` (frames every ``render_every`` control
    ticks of each pick, see ``EnvConfig``). After ``reset`` and each ``step`` the wrapper takes
    the env's new frames (so do not call ``render()`` yourself: the frames are handed out once);
    when the episode ends, or at the next ``reset`` or ``close`` for one cut short, it writes
    ``folder/<name_prefix>-<episode>.<format>`` (episodes counted from 0), atomically.

    Formats: ``mp4`` (H.264 through imageio-ffmpeg: ``pip install 'pilepick[video]'``) or
    ``gif`` (through Pillow, always installed). ``fps``: frames per second of the file; None
    takes the env's ``metadata["render_fps"]`` (10: at ``render_every=10`` ticks of 0.01 s, real
    time). ``episode_trigger(episode) -> bool`` picks the episodes to film (default all).
    ``videos`` lists what was written, as (path, frame count).
    """

    def __init__(self, env: gym.Env, folder: str | Path, *, format: str = "mp4", fps: float | None = None,
                 name_prefix: str = "episode", episode_trigger: Any = None) -> None:
        super().__init__(env)
        if env.render_mode != "rgb_array_list":
            raise InvalidArgumentError(f"RecordEpisodeVideo needs render_mode='rgb_array_list' (the frames of the "
                                       f"arm's motion), got {env.render_mode!r}")
        suffix = "." + str(format).lower().lstrip(".")
        if suffix not in VIDEO_SUFFIXES:
            raise UnknownNameError(f"unknown video format {format!r}; expected 'mp4' or 'gif'")
        if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
            raise InvalidArgumentError("writing mp4 needs imageio-ffmpeg: pip install 'pilepick[video]' "
                                       "(or format='gif')")
        rate = env.metadata.get("render_fps", 10) if fps is None else fps
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not np.isfinite(rate) or rate <= 0:
            raise InvalidArgumentError(f"fps must be a positive number, got {rate!r}")
        if not isinstance(name_prefix, str) or not name_prefix or "/" in name_prefix or "\\" in name_prefix:
            raise InvalidArgumentError(f"name_prefix must be a file name part without slashes, got {name_prefix!r}")
        if episode_trigger is not None and not callable(episode_trigger):
            raise InvalidArgumentError(f"episode_trigger must be None or callable(episode) -> bool, "
                                       f"got {episode_trigger!r}")
        self.folder = Path(folder)
        self.suffix = suffix
        self.fps = float(rate)
        self.name_prefix = name_prefix
        self.episode_trigger = episode_trigger or (lambda episode: True)
        self.episode = -1
        self.videos: list[tuple[Path, int]] = []
        self._frames: list[np.ndarray] = []
        self._filming = False

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self._finish()
        observation, info = self.env.reset(**kwargs)
        self.episode += 1
        self._filming = bool(self.episode_trigger(self.episode))
        self._take_frames()
        return observation, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._take_frames()
        if terminated or truncated:
            self._finish()
        return observation, reward, terminated, truncated, info

    def render(self) -> None:
        raise InvalidArgumentError("RecordEpisodeVideo takes the env's frames itself: render() would hand them out "
                                   "twice; read the videos in .videos")

    def close(self) -> None:
        self._finish()
        super().close()

    def _take_frames(self) -> None:
        frames = self.env.render()
        if self._filming and frames:
            self._frames.extend(np.asarray(f) for f in frames)

    def _finish(self) -> None:
        """Write the episode's frames, if any, and forget them."""
        frames, self._frames = self._frames, []
        filming, self._filming = self._filming, False
        if not filming or not frames:
            return
        path = self.folder / f"{self.name_prefix}-{self.episode}{self.suffix}"
        atomic_write_bytes(path, encode_video(frames, self.suffix, self.fps))
        self.videos.append((path, len(frames)))


def encode_video(frames: list[np.ndarray], suffix: str, fps: float) -> bytes:
    """The bytes of a ``.mp4`` (H.264, yuv420p) or ``.gif`` (looping) file of (H, W, 3) uint8 frames."""
    import imageio.v3 as iio

    if suffix == ".gif":
        return iio.imwrite("<bytes>", frames, extension=".gif", duration=1000.0 / fps, loop=0)
    # macro_block_size 2: any even frame size is written as it is (not padded to 16 with a warning).
    return iio.imwrite("<bytes>", frames, extension=".mp4", fps=fps, macro_block_size=2)
