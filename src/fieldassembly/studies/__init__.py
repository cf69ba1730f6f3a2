"""Studies built on plans and executions: section 4's uncertainty analysis, Monte Carlo runs and sweeps,
equilibria of potential fields, the orientation strategies the paper compares, and dry friction.

Conventions: ``docs/conventions.md``.
"""
