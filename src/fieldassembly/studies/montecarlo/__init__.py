"""Robustness at scale: Monte Carlo trials of whole plans, sweeps, durable results, scale-out."""
