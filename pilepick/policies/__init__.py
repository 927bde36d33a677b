"""Picking policies: random, greedy, height order (the paper's baseline) and occlusion-aware (the paper's)."""

from pilepick.policies.base import (POLICIES, GreedyPolicy, HeightPolicy, OcclusionPolicy, Policy, RandomPolicy,
                                    make_policy)

__all__ = ["POLICIES", "GreedyPolicy", "HeightPolicy", "OcclusionPolicy", "Policy", "RandomPolicy", "make_policy"]
