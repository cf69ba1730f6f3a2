"""The file-format layer: scenario files, their loading budgets, and the safe writing of outputs.

Conventions: ``docs/conventions.md``; every key: ``docs/scenario.md``.
"""
