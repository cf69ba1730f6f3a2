"""The jobs: compute, write and plot. ``fieldassembly run``, ``plan``, ``validate``, ``examples``,
``view``, ``preimage``, ``orient``, ``montecarlo`` and ``sweep`` each call one job here; the command
line only parses and calls.

Conventions: ``docs/conventions.md``. Every job writes through :mod:`fieldassembly.io.outputs`: an
output folder is claimed for the job's command first (new, empty, or the same command's own earlier
outputs with ``overwrite``), files appear only when all of them are written, and nothing a user
made is ever deleted. Every check of the inputs happens before anything is written.

This is the only package that reads a :class:`~fieldassembly.io.scenario.Scenario` *and* drives the
studies and figures: the file format itself imports nothing above the planner. Each name below is
imported from its module on first use, so a command loads only what it runs (``examples`` and
``--help`` start without the numerical libraries).
"""

from __future__ import annotations

from fieldassembly.lazy import lazy_exports

_MODULES = {
    "fieldassembly.app.jobs.common": ("load", "plan_scenario", "compare_strategies", "strategies_line",
                                      "ValidationOutcome", "validate_scenario", "shape_from_spec", "check_run_options", "scenario_uncertainty",
                                      "monte_carlo_spec"),
    "fieldassembly.app.jobs.examples": ("example_listing", "export_example"),
    "fieldassembly.app.jobs.run": ("OUTPUT_FILES", "VIEWER_PAGE", "RunOutcome", "build_report", "run_assembly"),
    "fieldassembly.app.jobs.view": ("ViewOutcome", "rebuild_viewer"),
    "fieldassembly.app.jobs.studies": ("PreimageOutcome", "run_preimage", "OrientOutcome", "run_orient"),
    "fieldassembly.app.jobs.montecarlo": ("MAX_FAILURE_PAGES", "MonteCarloJob", "MonteCarloOutcome", "SweepOutcome",
                                          "prepare_montecarlo", "run_montecarlo", "prepare_sweep", "run_sweep",
                                          "interrupted_message", "counterexample_yaml"),
    "fieldassembly.io.outputs": ("OutputClaim", "claim_output_directory", "to_jsonable"),
    "fieldassembly.studies.montecarlo.runner": ("parse_grid", "compute_backend"),
}
__getattr__, __dir__, __all__ = lazy_exports("fieldassembly.app.jobs", _MODULES, globals())
