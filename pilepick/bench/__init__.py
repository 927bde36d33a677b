"""Benchmarks of picking policies on seeded piles: run, summarise, report."""
