"""The baseline policies: random (a random visible object), greedy (the target when seen, else the
highest object) and height (the paper's height-order baseline: always the highest object)."""

from __future__ import annotations

from pilepick.perception.base import Perceived
from pilepick.policies.base import Policy
from pilepick.policies.choices import highest, target_instance, visible_instances
from pilepick.policies.pixels import depth_image

__all__ = ["GreedyPolicy", "HeightPolicy", "RandomPolicy"]


class RandomPolicy(Policy):
    """Pick a random visible object."""

    name = "random"

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        seen = visible_instances(perceived)
        return int(self.rng.choice(seen)) if seen else None


class GreedyPolicy(Policy):
    """Pick the target wherever it is visible; when it is not seen, dig: pick the highest object."""

    name = "greedy"

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        target = target_instance(observation, perceived)
        return target if target is not None else highest(perceived, depth_image(observation))


class HeightPolicy(Policy):
    """The paper's height-order baseline: always pick the highest object (from depth).

    The episode ends when the target has been picked, so the target is picked when it is the
    highest object.
    """

    name = "height"

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        return highest(perceived, depth_image(observation))
