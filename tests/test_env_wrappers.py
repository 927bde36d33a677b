"""The env's wrappers: the image observation for CNN policies (and PPO building on it), and
episode videos holding every frame of the arm's motion."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import imageio.v3 as iio
import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.env import PilePickEnv
from pilepick.env.wrappers import DEPTH_RANGE, ImageObservation, RecordEpisodeVideo, scale_depth

SMALL = dict(robot="floating", num_objects=3, width=64, height=48)


def test_scale_depth_maps_the_stated_range_to_0_255() -> None:
    near, far = DEPTH_RANGE
    depth = np.array([[0.0, near, (near + far) / 2], [far, far + 1.0, 5.0]], np.float32)
    assert scale_depth(depth).tolist() == [[0, 0, 128], [255, 255, 255]]
    assert scale_depth(depth[..., None]).shape == (2, 3, 1)


def test_image_observation_with_a_target_key() -> None:
    env = ImageObservation(PilePickEnv(**SMALL))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    image = obs["image"]
    assert image.shape == (48, 64, 5) and image.dtype == np.uint8
    raw = env.unwrapped._observation()
    np.testing.assert_array_equal(image[..., :3], raw["rgb"])
    np.testing.assert_array_equal(image[..., 3], scale_depth(raw["depth"][..., 0]))
    np.testing.assert_array_equal(image[..., 4], raw["bin_mask"].astype(np.uint8) * 255)
    assert set(np.unique(image[..., 4])) == {0, 255}
    assert int(obs["target"]) == int(raw["target"])
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    env.close()


def test_image_observation_with_a_target_channel_for_cnn_policy() -> None:
    env = ImageObservation(PilePickEnv(**SMALL), target="channel", depth_range=(0.5, 1.0))
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs) and obs.shape == (48, 64, 6)
    assert (obs[..., 5] == int(env.unwrapped._observation()["target"])).all()
    env.close()


def test_image_observation_is_what_sb3_reads_as_images() -> None:
    preprocessing = pytest.importorskip("stable_baselines3.common.preprocessing")
    env = ImageObservation(PilePickEnv(**SMALL))
    assert preprocessing.is_image_space(env.observation_space["image"])
    channel = ImageObservation(PilePickEnv(**SMALL), target="channel")
    assert preprocessing.is_image_space(channel.observation_space)


@pytest.mark.parametrize("kwargs, error, message", [
    ({"target": "onehot"}, UnknownNameError, "target mode"),
    ({"depth_range": (1.0, 0.5)}, InvalidArgumentError, "near < far"),
    ({"depth_range": (0.5, float("nan"))}, InvalidArgumentError, "depth_range"),
    ({"depth_range": 1.0}, InvalidArgumentError, "depth_range"),
])
def test_image_observation_bad_arguments(kwargs: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        ImageObservation(PilePickEnv(**SMALL), **kwargs)


def _picks(env, seed: int, picks: int) -> list[np.ndarray]:  # noqa: ANN001
    """Reset, then ``picks`` picks at pixels of the source bin (the same for the same seed)."""
    obs, _ = env.reset(seed=seed)
    mask = obs["bin_mask"] if isinstance(obs, dict) and "bin_mask" in obs else env.unwrapped._observation()["bin_mask"]
    rows, cols = np.nonzero(mask)
    rng = np.random.default_rng(seed)
    actions = []
    for _ in range(picks):
        k = int(rng.integers(len(rows)))
        actions.append(np.array([rows[k], cols[k]]))
        *_, terminated, truncated, _ = env.step(actions[-1])
        if terminated or truncated:
            break
    return actions


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_the_video_holds_every_frame_of_the_motion(tmp_path, fmt: str) -> None:
    if fmt == "mp4":
        pytest.importorskip("imageio_ffmpeg")
    config = dict(SMALL, num_objects=6, render_every=25, pick_budget=3)
    reference = PilePickEnv(render_mode="rgb_array_list", **config)
    actions = _picks(reference, 2, 3)
    frames = reference.render()  # every frame of the episode: its start, then the motion of each pick
    reference.close()
    assert len(frames) > 3 * len(actions) + 1  # a film of the motion, not one frame per pick

    env = RecordEpisodeVideo(PilePickEnv(render_mode="rgb_array_list", **config), tmp_path / "videos", format=fmt)
    _picks(env, 2, 3)
    env.close()
    ((path, count),) = env.videos
    assert path == tmp_path / "videos" / f"episode-0.{fmt}" and count == len(frames)
    video = iio.imread(path)
    assert video.shape == (len(frames), *frames[0].shape)
    if fmt == "gif":  # lossless: the very frames
        np.testing.assert_array_equal(video[-1], frames[-1])
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # written atomically


def test_video_wrapper_checks_its_settings(tmp_path) -> None:
    with pytest.raises(InvalidArgumentError, match="rgb_array_list"):
        RecordEpisodeVideo(PilePickEnv(render_mode="rgb_array", **SMALL), tmp_path)
    env = PilePickEnv(render_mode="rgb_array_list", **SMALL)
    with pytest.raises(UnknownNameError, match="avi"):
        RecordEpisodeVideo(env, tmp_path, format="avi")
    with pytest.raises(InvalidArgumentError, match="fps"):
        RecordEpisodeVideo(env, tmp_path, format="gif", fps=0)
    wrapped = RecordEpisodeVideo(env, tmp_path, format="gif", episode_trigger=lambda k: k == 1)
    wrapped.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match="takes the env's frames itself"):
        wrapped.render()
    wrapped.reset(seed=1)  # episode 0 is cut short and not filmed; episode 1 is
    wrapped.close()
    assert [p.name for p, _ in wrapped.videos] == ["episode-1.gif"]


PPO_SCRIPT = textwrap.dedent("""
    import pilepick
    from stable_baselines3 import PPO
    from pilepick.env import PilePickEnv
    from pilepick.env.wrappers import ImageObservation

    env = ImageObservation(PilePickEnv(robot="floating", num_objects=3, width=64, height=48, privileged=False))
    model = PPO("MultiInputPolicy", env, n_steps=8, batch_size=8, n_epochs=1, seed=0, device="cpu")
    params = sum(p.numel() for p in model.policy.parameters())
    assert type(model.policy.features_extractor.extractors["image"]).__name__ == "NatureCNN"
    model.learn(total_timesteps=8)
    print("PARAMS", params, "STEPS", model.num_timesteps)
""")


@pytest.mark.timeout(300)
def test_ppo_builds_and_learns_on_the_image_observation_in_a_fresh_process() -> None:
    pytest.importorskip("stable_baselines3")
    out = subprocess.run([sys.executable, "-c", PPO_SCRIPT], capture_output=True, text=True, timeout=240,
                         check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    words = out.stdout.split()
    params, steps = int(words[words.index("PARAMS") + 1]), int(words[words.index("STEPS") + 1])
    assert steps >= 8
    assert params < 2_000_000  # a CNN, not the 35M-parameter MLP of the flattened default observation
