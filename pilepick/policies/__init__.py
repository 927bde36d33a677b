"""Picking policies: random, greedy, height order (the paper's baseline) and occlusion-aware (the paper's)."""

from pilepick.policies.base import (POLICIES, GreedyPolicy, HeightPolicy, OcclusionPolicy, Policy, RandomPolicy,
                                    check_policy, make_policy, parse_policy_spec, split_policy_list)
from pilepick.policies.filters import authors_filter

__all__ = ["POLICIES", "GreedyPolicy", "HeightPolicy", "OcclusionPolicy", "Policy", "RandomPolicy", "authors_filter",
           "check_policy", "make_policy", "parse_policy_spec", "split_policy_list"]
