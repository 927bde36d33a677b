"""Simulation: the MuJoCo scene, piles, rendering, ground truth and occlusion status."""
