"""Perception: what a policy knows of the pile, from ground truth (oracle) or from a model.

Each name has one home; import it from there:

* :mod:`pilepick.perception.base`: :class:`Perception` (the interface), :class:`Perceived` (the
  instances of one observation with their occlusion status), :func:`perceived_from_masks`.
* :mod:`pilepick.perception.oracle`: :class:`OraclePerception` (the exact ground truth).
* :mod:`pilepick.perception.learned`: :class:`LearnedPerception` (a trained segmenter).
* :mod:`pilepick.perception.registry`: perceptions by spec string (``make_perception``,
  ``register_perception``, the ``pilepick.perceptions`` entry-point group).
"""
