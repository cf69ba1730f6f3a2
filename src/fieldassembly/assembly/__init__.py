"""The assembly layer: the task (:mod:`~fieldassembly.assembly.problem`), the planner and its stage
planners (:mod:`~fieldassembly.assembly.planning`), the execution of a plan and the one meaning of success
(:mod:`~fieldassembly.assembly.judge`).

Conventions: ``docs/conventions.md``.
"""
