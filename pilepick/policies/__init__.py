"""Picking policies: random, greedy, height order (the paper's baseline) and occlusion-aware (the paper's).

Each name has one home; import it from there:

* :mod:`pilepick.policies.base`: :class:`Policy`, the interface every policy extends.
* :mod:`pilepick.policies.baselines`: :class:`RandomPolicy`, :class:`GreedyPolicy`, :class:`HeightPolicy`.
* :mod:`pilepick.policies.planner`: :class:`OcclusionPolicy`, the paper's planner.
* :mod:`pilepick.policies.choices`: the rules that choose one instance (highest, largest free, target).
* :mod:`pilepick.policies.registry`: policies by spec string (``make_policy``, ``register_policy``, the
  ``pilepick.policies`` entry-point group).
* :mod:`pilepick.policies.filters`, :mod:`pilepick.policies.pixels`: the authors' clean-up of the
  perceived instances; where on a mask to pick.
"""
