"""The view job: rebuild a run's viewer page from its report.json, re-executing the recorded scenario.

Conventions: ``docs/conventions.md``."""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from fieldassembly.app.jobs.common import plan_and_execute
from fieldassembly.app.jobs.run import VIEWER_PAGE
from fieldassembly.assembly.execution import ExecutionResult
from fieldassembly.assembly.planning import AssemblyPlan
from fieldassembly.assembly.problem import ROLES, AssemblyProblem
from fieldassembly.errors import OutputError, ScenarioError, ViewerDataError
from fieldassembly.io.loading import MAX_DEPTH, check_tree
from fieldassembly.io.outputs import (
    claim_output_directory,
    new_file_path,
    record_outputs,
    write_text_atomic,
)
from fieldassembly.io.scenario import (
    parse_scenario,
)

__all__ = ["ViewOutcome", "rebuild_viewer"]


MAX_REPORT_BYTES = 8 * 1024 * 1024
"""Largest report.json ``view`` reads: twice the largest scenario file (a run's report echoes its scenario
and is otherwise some tens of kilobytes); parsing one this large peaks at about 250 MB."""

REPLAY_TOLERANCE = 1e-9
"""How closely ``view``'s re-execution must reproduce every stage end pose of the report: angles in
radians, positions relative to the workspace size (the same code gives the same numbers)."""


@dataclass(frozen=True, eq=False)
class ViewOutcome:
    """What ``fieldassembly view`` did: the run re-executed from its report, and the page written.

    Attributes
    ----------
    report_path : Path
    problem, plan, result
        The scenario's problem and plan, and their re-execution.
    difference : float
        Largest difference of a stage end pose from the report's (positions over the workspace size,
        angles in radians); at most :data:`REPLAY_TOLERANCE`.
    page : Path
        The viewer page written.
    """

    report_path: Path
    problem: AssemblyProblem
    plan: AssemblyPlan
    result: ExecutionResult
    difference: float
    page: Path


def _read_report(path: Path) -> dict:
    """A run's report.json: a regular UTF-8 JSON file with the scenario echo and the execution."""
    try:
        info = os.stat(path)
    except OSError as exc:
        raise ViewerDataError(f"{path}: cannot read the report ({exc.strerror or exc})") from None
    if not stat.S_ISREG(info.st_mode):
        raise ViewerDataError(f"{path}: is not a regular file; expected the report.json of 'fieldassembly run' "
                              "or the folder holding it")
    if info.st_size > MAX_REPORT_BYTES:
        raise ViewerDataError(f"{path}: is {info.st_size} bytes; a run report has at most {MAX_REPORT_BYTES}")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ViewerDataError(f"{path}: cannot read the report ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ViewerDataError(f"{path}: is not a JSON report ({str(exc)[:80]})") from None
    depth = _nesting(text)
    if depth > MAX_DEPTH:
        raise ViewerDataError(f"{path}: is not a report of 'fieldassembly run': its JSON is nested {depth} levels "
                              f"deep, a report at most {MAX_DEPTH}")
    try:
        report = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ViewerDataError(f"{path}: is not a JSON report ({str(exc)[:80]})") from None
    execution = report.get("execution") if isinstance(report, dict) else None
    stages = execution.get("stages") if isinstance(execution, dict) else None
    if not (isinstance(report.get("scenario") if isinstance(report, dict) else None, dict)
            and isinstance(stages, list) and stages
            and all(isinstance(s, dict) and isinstance(s.get("end_poses"), dict) for s in stages)):
        raise ViewerDataError(f"{path}: is not a report of 'fieldassembly run' (expected the keys scenario and "
                              "execution.stages[].end_poses)")
    try:
        check_tree(report["scenario"], f"{path}: scenario")
    except ScenarioError as exc:
        raise ViewerDataError(str(exc)) from None
    return report


def _nesting(text: str) -> int:
    """The deepest nesting of brackets in JSON text, strings set aside (one linear pass in C)."""
    bare = _JSON_STRING.sub("", text)
    opens = np.frombuffer(bare.encode("ascii", "replace"), dtype=np.uint8)
    step = (opens == ord("[")).astype(np.int64) + (opens == ord("{")) - (opens == ord("]")) - (opens == ord("}"))
    return int(np.cumsum(step).max(initial=0))


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _replay_difference(path: Path, report: dict, problem: AssemblyProblem, result: ExecutionResult) -> float:
    """The largest difference of a re-executed stage end pose from the report's; raises beyond the tolerance."""
    stages = report["execution"]["stages"]
    names = [s.get("name") for s in stages]
    if names != [s.name for s in result.stages]:
        raise ViewerDataError(f"{path}: the report's stages {names} are not those its scenario plans now "
                              f"({[s.name for s in result.stages]}); run 'fieldassembly run' again")
    scale = max(problem.workspace.width, problem.workspace.height)
    worst = 0.0
    for i, (stage, ran) in enumerate(zip(stages, result.stages)):
        for role in ROLES:
            where = f"execution.stages[{i}].end_poses.{role}"
            try:
                recorded = np.asarray(stage["end_poses"][str(role)], dtype=float).reshape(3)
            except (KeyError, TypeError, ValueError):
                raise ViewerDataError(f"{path}: {where}: expected a pose [x, y, theta]") from None
            pose = ran.end_poses[role].as_array()
            difference = max(float(np.abs(pose[:2] - recorded[:2]).max()) / scale, abs(float(pose[2] - recorded[2])))
            if not difference <= REPLAY_TOLERANCE:
                raise ViewerDataError(f"{path}: {where}: the run re-executed from the report's scenario ends at "
                                      f"{pose.tolist()}, the report says {recorded.tolist()} (a difference of "
                                      f"{difference:.3g}, allowed {REPLAY_TOLERANCE:g}); the report comes from "
                                      "another version or was edited: run 'fieldassembly run' again")
            worst = max(worst, difference)
    return worst


def rebuild_viewer(source: str | Path, out: str | Path | None = None, overwrite: bool = False,
                   progress: Callable[[str], None] | None = None) -> ViewOutcome:
    """Rebuild a run's ``viewer.html`` from its outputs (``fieldassembly view``).

    The report records the scenario (its echo); the run is planned and executed again from it, and
    every stage end pose must equal the report's to :data:`REPLAY_TOLERANCE` before anything is
    written.

    Parameters
    ----------
    source : path
        A folder written by ``fieldassembly run``, or its ``report.json``.
    out : path, optional
        Where to write the page; it must not exist. By default ``viewer.html`` in the run's folder,
        which must be a folder of ``run``'s outputs (its manifest): the page is recorded there.
    overwrite : bool
        Replace the run folder's own earlier ``viewer.html`` (never anything else).
    progress : callable, optional
        Called with a short description before each step.

    Raises
    ------
    ViewerDataError
        Not a run report, or a report its re-execution does not reproduce.
    OutputError
        The page's place is refused (see :mod:`fieldassembly.io.outputs`).
    ScenarioError
        The report's scenario is not a valid scenario (the message has its key path).
    """
    say = progress or (lambda message: None)
    source = Path(source)
    path = source / "report.json" if source.is_dir() else source
    report = _read_report(path)
    claim = None
    if out is None:
        folder = path.parent
        try:
            claim = claim_output_directory(folder, "run", overwrite=True)
        except OutputError as exc:
            raise OutputError(f"{folder}: {VIEWER_PAGE} is written into a folder of 'fieldassembly run' outputs, and "
                              f"this one is refused ({exc}); give --out FILE.html to write the page elsewhere") from None
        page = folder / VIEWER_PAGE
        if (page.exists() or page.is_symlink()) and not overwrite:
            raise OutputError(f"{page}: already exists (this run's viewer page); add --overwrite to replace it")
    else:
        page = new_file_path(out, "--out")
    with claim or contextlib.nullcontext():
        return _rebuild(path, report, page, claim, say)


def _rebuild(path: Path, report: dict, page: Path, claim, say) -> ViewOutcome:
    """Re-execute the report's scenario, compare, and write the page (into the claimed run folder, or a new file)."""
    scenario = parse_scenario(report["scenario"], source=f"{path}: scenario")
    problem = scenario.to_problem()
    plan, result = plan_and_execute(scenario, problem, say)
    difference = _replay_difference(path, report, problem, result)
    from fieldassembly.app.viz.viewer import build_viewer_data, render_viewer_html

    say(f"writing {page.name}")
    text = render_viewer_html(build_viewer_data(problem, plan, result))
    if claim is not None:
        record_outputs(claim, [VIEWER_PAGE])
        write_text_atomic(page, text)
    else:
        write_text_atomic(page, text, exclusive=True)
    return ViewOutcome(path, problem, plan, result, difference, page)
