"""Monte Carlo benchmark: batch-engine throughput, speed-up over a naive reference, memory, scaling.

Prints figures; asserts nothing (issue 5, "Performance"). Run::

    python benchmarks/montecarlo.py            # full: 10^6 trials for the memory figure (~15 min)
    python benchmarks/montecarlo.py --quick    # 10^5 trials for memory, no 10^5 scaling point (~3 min)

Sections
--------
1. Throughput of the batch engine on the default example (``rectangle_in_slot``) under a realistic
   uncertainty model: in-process :func:`run_batch` on chunks of 500, and end to end through
   :func:`run_montecarlo` (local backend, SQLite store in a temporary directory) with 1 and 2
   workers. Also the fraction of trials the batch engine handed to the exact per-trial engine.
2. Speed-up over a naive per-trial reference defined here: scipy ``solve_ivp`` (DOP853, rtol 1e-10,
   atol 1e-12) with shapely clipping of each posed part by each half plane at every right-hand-side
   evaluation and the exact affine resultant over the clipped piece. Final poses are compared with
   the batch engine's on the same trials.
3. Peak memory streaming ``--memory-trials`` trials (default 10^6) with 2 workers, measured in a
   fresh child process so the other sections do not inflate it: coordinator ``RUSAGE_SELF`` and
   workers ``RUSAGE_CHILDREN`` ``ru_maxrss``, plus the coordinator's high-water mark while the
   chunks were streaming (before the final summary reads the store back).
4. Scaling: throughput against N with in-process ``run_batch`` (and against the block size), and
   against the number of workers with ``run_montecarlo``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy
import shapely
from scipy.integrate import solve_ivp
from shapely.geometry.polygon import orient

import fieldassembly
from fieldassembly.app.jobs.montecarlo import prepare_montecarlo, run_montecarlo
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.geometry.moments import rings_moments
from fieldassembly.io.scenario import load_example
from fieldassembly.physics.fields.base import FieldSum
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.sampling import (
    ROLES,
    ErrorModel,
    MonteCarloSpec,
    draw_trials,
    trial_stages,
    trial_plan,
    trial_problem,
)

CHUNK = 500
BIG = 1.0e4          # half-width of the polygons standing for the half planes x <= 0 and x >= 0
RTOL, ATOL = 1e-10, 1e-12


def make_spec(trials: int, seed: int, chunk_size: int = CHUNK) -> MonteCarloSpec:
    """A realistic uncertainty model: small sensing, field, damping and timing errors; uniform starts."""
    return MonteCarloSpec(
        trials=trials, seed=seed, chunk_size=chunk_size,
        initial_positions="uniform", initial_orientations="fixed",
        sensing_error=ErrorModel(1e-4),                 # rad, Gaussian
        radial_error=ErrorModel(1e-2),                  # relative, Gaussian
        curl_error=ErrorModel(1e-4),
        push_error=ErrorModel(2e-5),
        damping_error=ErrorModel(2e-5),
        timing_jitter=ErrorModel(0.05, "bounded"),      # time units, uniform on +-0.05 per stage
    )


def describe_spec(spec: MonteCarloSpec) -> str:
    parts = [f"initial positions {spec.initial_positions}", f"orientations {spec.initial_orientations}"]
    for name in ("sensing_error", "radial_error", "curl_error", "push_error", "damping_error", "timing_jitter"):
        e = getattr(spec, name)
        parts.append(f"{name} {e.distribution} {e.scale:g}")
    return ", ".join(parts)


# ----------------------------------------------------------------------------------------------
# printing helpers
# ----------------------------------------------------------------------------------------------


def table(headers: list[str], rows: list[list], indent: str = "  ") -> str:
    cells = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    line = indent + "  ".join("-" * w for w in widths)
    out = [indent + "  ".join(h.rjust(w) for h, w in zip(headers, widths)), line]
    out += [indent + "  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    return "\n".join(out)


def section(title: str) -> None:
    print()
    print(title)
    print("=" * len(title))
    print(f"(load average {' / '.join(f'{x:.2f}' for x in os.getloadavg())} over 1 / 5 / 15 min at the start of "
          f"this section; on a 2-core machine anything above ~1 besides this benchmark competes with it)")
    sys.stdout.flush()


def fmt_rate(x: float) -> str:
    return f"{x:,.0f}"


# ----------------------------------------------------------------------------------------------
# machine facts
# ----------------------------------------------------------------------------------------------


def machine_facts() -> list[tuple[str, str]]:
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    try:
        nproc = subprocess.run(["nproc"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        nproc = "?"
    mem = "?"
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem = f"{int(line.split()[1]) / 1024 / 1024:.1f} GiB"
    except OSError:
        pass
    try:
        import numba  # noqa: F401

        numba_version = numba.__version__
    except ImportError:
        numba_version = "not installed"
    return [
        ("nproc", nproc),
        ("os.cpu_count / affinity", f"{os.cpu_count()} / {affinity}"),
        ("cpu", cpu),
        ("memory", mem),
        ("platform", platform.platform()),
        ("python", platform.python_version()),
        ("numpy", np.__version__),
        ("scipy", scipy.__version__),
        ("shapely", f"{shapely.__version__} (GEOS {shapely.geos_version_string})"),
        ("numba", numba_version),
        ("fieldassembly", getattr(fieldassembly, "__version__", "?")),
    ]


# ----------------------------------------------------------------------------------------------
# the naive per-trial reference
# ----------------------------------------------------------------------------------------------

HALF_PLANE_POLYGONS = {
    "left": shapely.box(-BIG, -BIG, 0.0, BIG),    # x <= 0
    "right": shapely.box(0.0, -BIG, BIG, BIG),    # x >= 0
}


def _affine_terms(hpf) -> list:
    """(A, b, profile) of every affine field a half plane applies (a confined field or a FieldSum)."""
    if hpf.field is None:
        return []
    fields = hpf.field.fields if isinstance(hpf.field, FieldSum) else (hpf.field,)
    out = []
    for f in fields:
        a, b = f.affine()
        out.append((np.array(a, dtype=float), np.array(b, dtype=float), f.profile))
    return out


def _clipped_moments(poly, half_plane, origin):
    """Moments of ``poly`` ∩ half plane by shapely clipping: shells CCW, holes CW."""
    piece = shapely.intersection(poly, half_plane)
    rings = []
    for g in shapely.get_parts(piece):
        if g.geom_type != "Polygon" or g.is_empty:
            continue
        g = orient(g, sign=1.0)
        rings.append(np.asarray(g.exterior.coords)[:-1])
        rings.extend(np.asarray(r.coords)[:-1] for r in g.interiors)
    return rings_moments(rings, origin=origin)


class ReferenceTrial:
    """One trial integrated stage by stage with solve_ivp, shapely clipping at every RHS evaluation."""

    def __init__(self, problem, tplan, tproblem):
        self.parts = [problem.part(r) for r in ROLES]
        self.plan = tplan
        self.problem = tproblem
        self.k = float(tplan.damping)
        self.decay = np.array([self.k / p.density for p in self.parts])
        self.nfev = 0

    def _rhs_factory(self, terms_by_side):
        parts, decay = self.parts, self.decay

        def rhs(t, y):
            self.nfev += 1
            out = np.empty_like(y)
            for i, part in enumerate(parts):
                s = y[6 * i:6 * i + 6]
                c = s[:2]
                pose = part.pose_from_centroid(c, s[2])
                poly = part.polygon_world(pose)
                force = np.zeros(2)
                torque = 0.0
                for side, terms in terms_by_side:
                    if not terms:
                        continue
                    m = _clipped_moments(poly, HALF_PLANE_POLYGONS[side], c)   # at every evaluation
                    if m.area == 0.0:
                        continue
                    cr, j = m.centroid, m.second_moments
                    for a, b, profile in terms:
                        g = float(profile(t))
                        f = m.area * (a @ cr + b)
                        d = cr - c
                        tq = (d[0] * f[1] - d[1] * f[0] + a[1, 0] * j[0, 0] - a[0, 1] * j[1, 1]
                              + (a[1, 1] - a[0, 0]) * j[0, 1])
                        force += g * f
                        torque += g * tq
                out[6 * i:6 * i + 3] = s[3:6]
                out[6 * i + 3] = force[0] / part.mass - decay[i] * s[3]
                out[6 * i + 4] = force[1] / part.mass - decay[i] * s[4]
                out[6 * i + 5] = torque / part.inertia - decay[i] * s[5]
            return out

        return rhs

    def run(self) -> dict:
        y = []
        for role, part in zip(ROLES, self.parts):
            pose = self.problem.pose(role)
            c = part.centroid_world(pose)
            y.extend([c[0], c[1], pose.theta, 0.0, 0.0, 0.0])
        y = np.array(y)
        for stage in self.plan.stages:
            terms = [(side, _affine_terms(hpf)) for side, hpf in stage.fields.items()]
            rhs = self._rhs_factory(terms)
            T = float(stage.duration)
            # restart at the stage start and at every FadeOut end (tau pi / 2): the profile's kink
            cuts = {0.0, T}
            for _, tl in terms:
                for _, _, profile in tl:
                    cuts.update(p for p in profile.breakpoints if 0.0 < p < T)
            cuts = sorted(cuts)
            for t0, t1 in zip(cuts[:-1], cuts[1:]):
                sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=RTOL, atol=ATOL)
                if not sol.success:
                    raise RuntimeError(f"solve_ivp failed in stage {stage.name!r}: {sol.message}")
                y = sol.y[:, -1].copy()
        return {role: part.pose_from_centroid(y[6 * i:6 * i + 2], y[6 * i + 2]).as_array()
                for i, (role, part) in enumerate(zip(ROLES, self.parts))}


def wrap(a):
    return np.remainder(np.asarray(a) + math.pi, 2 * math.pi) - math.pi


# ----------------------------------------------------------------------------------------------
# measurements
# ----------------------------------------------------------------------------------------------


def run_inprocess(problem, plan, spec, n: int, chunk: int, start: int = 0) -> dict:
    """draw_trials + run_batch on consecutive chunks; times both separately."""
    t_draw = t_batch = 0.0
    exact = successes = 0
    chunk_rates = []
    for a in range(start, start + n, chunk):
        b = min(a + chunk, start + n)
        t0 = time.perf_counter()
        trials = draw_trials(problem, plan, spec, a, b)
        t1 = time.perf_counter()
        res = run_batch(problem, plan, trials)
        t2 = time.perf_counter()
        t_draw += t1 - t0
        t_batch += t2 - t1
        chunk_rates.append((b - a) / (t2 - t1))
        exact += int(np.sum(res.exact))
        successes += int(np.sum(res.success))
    return {"n": n, "t_draw": t_draw, "t_batch": t_batch, "exact": exact, "successes": successes,
            "chunk_rates": np.array(chunk_rates)}


def run_mc(scenario, spec, workers: int) -> dict:
    marks = []       # (trials written, seconds) at each chunk written

    with tempfile.TemporaryDirectory(prefix="fa-bench-mc-") as tmp:
        t0 = time.perf_counter()
        outcome = run_montecarlo(prepare_montecarlo(scenario, Path(tmp) / "run", spec), workers=workers, viewers=False,
                                 figures=False, on_chunk=lambda point, n: marks.append(
                                     ((marks[-1][0] if marks else 0) + n, time.perf_counter() - t0)))
        wall = time.perf_counter() - t0
        size = (Path(tmp) / "run" / "results.sqlite").stat().st_size
    s = outcome.to_dict()
    # steady state: from the workers-th chunk written (all workers up) to the last one
    k = min(workers, len(marks)) - 1
    steady = ((marks[-1][0] - marks[k][0]) / (marks[-1][1] - marks[k][1])
              if len(marks) > k + 1 and marks[-1][1] > marks[k][1] else float("nan"))
    return {"wall": wall, "compute": s["seconds_this_session"], "steady": steady, "first_chunk": marks[0][1],
            "trials": s["trials"],
            "exact": s["exact_fallback_trials"], "success_rate": s["success_rate"], "wilson": s["wilson_95"],
            "failures": s["failures"], "db_bytes": size}


def _vm(field: str) -> float:
    """A /proc/self/status field (VmRSS, VmHWM) in MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def memory_child(trials: int, workers: int, seed: int) -> None:
    """Entry point of the child process of section 3: stream ``trials`` trials, print JSON figures."""
    scenario = load_example()
    spec = make_spec(trials, seed)
    n_chunks = math.ceil(trials / spec.chunk_size)
    marks = {max(1, round(n_chunks * f)): f for f in (0.1, 0.25, 0.5, 0.75, 1.0)}
    seen = {"chunks": 0, "trials": 0, "hwm_streaming": 0.0, "rss_last": 0.0, "t_last": 0.0, "t_first": 0.0,
            "timeline": []}
    t0 = time.perf_counter()

    def on_chunk(point, n):
        seen["chunks"] += 1
        seen["trials"] += n
        now = time.perf_counter() - t0
        if seen["chunks"] == 1:
            seen["t_first"] = now
        seen["hwm_streaming"] = _vm("VmHWM")
        seen["rss_last"] = _vm("VmRSS")
        seen["t_last"] = now
        if seen["chunks"] in marks:
            seen["timeline"].append([seen["trials"], now, seen["rss_last"]])

    with tempfile.TemporaryDirectory(prefix="fa-bench-mem-") as tmp:
        rss_start = _vm("VmRSS")
        outcome = run_montecarlo(prepare_montecarlo(scenario, Path(tmp) / "run", spec), workers=workers, viewers=False,
                                 figures=False, on_chunk=on_chunk)
        wall = time.perf_counter() - t0
        db_bytes = (Path(tmp) / "run" / "results.sqlite").stat().st_size
    self_ru = resource.getrusage(resource.RUSAGE_SELF)
    child_ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    s = outcome.to_dict()
    print(json.dumps({
        "trials": s["trials"], "workers": workers, "wall": wall, "compute": s["seconds_this_session"],
        "streaming_seconds": seen["t_last"], "first_chunk_seconds": seen["t_first"], "chunks": seen["chunks"],
        "timeline": seen["timeline"],
        "rss_start_mb": rss_start, "hwm_streaming_mb": seen["hwm_streaming"], "rss_last_chunk_mb": seen["rss_last"],
        "self_maxrss_mb": self_ru.ru_maxrss / 1024.0, "children_maxrss_mb": child_ru.ru_maxrss / 1024.0,
        "children_cpu_s": child_ru.ru_utime + child_ru.ru_stime, "self_cpu_s": self_ru.ru_utime + self_ru.ru_stime,
        "db_bytes": db_bytes, "exact": s["exact_fallback_trials"], "success_rate": s["success_rate"],
        "loadavg_end": os.getloadavg(),
    }))


# ----------------------------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------------------------


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="10^5 trials for the memory figure (unless --memory-trials) and no 10^5 scaling point")
    ap.add_argument("--trials", type=int, default=10_000,
                    help="trials for the throughput figures (default 10^4)")
    ap.add_argument("--reference-trials", type=int, default=20, help="trials run by the naive reference (default 20)")
    ap.add_argument("--memory-trials", type=int, default=None,
                    help="trials streamed for the peak-memory figure (default 10^6, 10^5 with --quick; 0 skips)")
    ap.add_argument("--memory-workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--memory-child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_child is not None:
        memory_child(args.memory_child, args.memory_workers, args.seed)
        return
    memory_trials = args.memory_trials if args.memory_trials is not None else (100_000 if args.quick else 1_000_000)
    started = time.perf_counter()

    print("fieldassembly Monte Carlo benchmark" + (" (--quick)" if args.quick else ""))
    print(table(["machine", "value"], machine_facts()))

    scenario = load_example()
    problem = scenario.to_problem()
    plan = plan_assembly(problem, scenario.planner_settings())
    spec = make_spec(args.trials, args.seed)
    print(f"\nexample: {scenario.name}; plan stages: "
          + ", ".join(f"{s.name} ({s.duration:.2f})" for s in plan.stages)
          + f"; total {plan.total_duration:.2f} time units; feasible {plan.feasible}")
    print(f"uncertainty model: {describe_spec(spec)}; seed {spec.seed}")

    # warm-up (imports, caches), not counted
    run_batch(problem, plan, draw_trials(problem, plan, spec, 10**9, 10**9 + 100))

    # ---- 1. throughput ------------------------------------------------------------------------
    section(f"1. Throughput (default example, {args.trials:,} trials)")
    inproc = run_inprocess(problem, plan, spec, args.trials, CHUNK)
    rate_batch = inproc["n"] / inproc["t_batch"]
    rate_draw_batch = inproc["n"] / (inproc["t_batch"] + inproc["t_draw"])
    cr = inproc["chunk_rates"]
    print(f"(a) in-process, chunks of {CHUNK}:")
    print(table(["measure", "trials/s", "seconds"], [
        ["run_batch only", fmt_rate(rate_batch), f"{inproc['t_batch']:.2f}"],
        ["draw_trials + run_batch", fmt_rate(rate_draw_batch), f"{inproc['t_batch'] + inproc['t_draw']:.2f}"],
        ["per chunk, run_batch: min / median / max",
         f"{cr.min():,.0f} / {np.median(cr):,.0f} / {cr.max():,.0f}", ""],
    ]))
    print(f"    exact-engine fallback: {inproc['exact']} of {inproc['n']} trials "
          f"({inproc['exact'] / inproc['n']:.3%}); success rate {inproc['successes'] / inproc['n']:.2%}")
    sys.stdout.flush()

    mc = {}
    for w in (1, 2):
        mc[w] = run_mc(scenario, spec, w)
    print(f"(b) run_montecarlo, local backend, SQLite store in a temp dir, chunk_size {CHUNK}, figures off:")
    rows = []
    for w, r in mc.items():
        rows.append([w, r["trials"], fmt_rate(r["trials"] / r["wall"]), fmt_rate(r["steady"]),
                     f"{r['wall']:.2f}", f"{r['first_chunk']:.2f}", f"{r['exact']} ({r['exact'] / r['trials']:.3%})",
                     f"{r['success_rate']:.2%} [{r['wilson'][0]:.2%}, {r['wilson'][1]:.2%}]"])
    print(table(["workers", "trials", "trials/s (wall)", "trials/s (steady)", "wall s", "1st chunk s",
                 "exact fallback", "success (Wilson 95%)"], rows))
    print("    wall = the whole run_montecarlo call (pool start-up, store writes, summary); steady = chunks "
          "written per second once every worker has delivered its first chunk")
    print(f"    failures (workers=2): {mc[2]['failures']}")

    # ---- 2. speed-up over the naive reference ----------------------------------------------------
    n_ref = args.reference_trials
    section(f"2. Speed-up over a naive reference ({n_ref} trials)")
    print(f"reference: solve_ivp DOP853 rtol {RTOL:g} atol {ATOL:g}, stage by stage, restarted at each stage "
          "start and FadeOut end; shapely clipping of each part by each active half plane at every RHS "
          "evaluation, exact affine resultant over the clipped piece")
    ref_trials = draw_trials(problem, plan, spec, 0, n_ref)
    batch_ref = run_batch(problem, plan, ref_trials)
    arrays = trial_stages(plan, problem, ref_trials)
    ref_poses = {r: np.zeros((n_ref, 3)) for r in ROLES}
    nfev = []
    t0 = time.perf_counter()
    for row in range(n_ref):
        trial = ReferenceTrial(problem, trial_plan(plan, problem, ref_trials, row, arrays),
                               trial_problem(problem, ref_trials, row))
        out = trial.run()
        nfev.append(trial.nfev)
        for r in ROLES:
            ref_poses[r][row] = out[r]
    t_ref = time.perf_counter() - t0
    rate_ref = n_ref / t_ref
    diffs = {}
    for r in ROLES:
        d = ref_poses[r] - batch_ref.final_poses[r]
        d[:, 2] = wrap(d[:, 2])
        diffs[r] = np.abs(d)
    per_trial = np.maximum(diffs["inserting"].max(axis=1), diffs["inserted"].max(axis=1))
    worst = int(np.argmax(per_trial))
    print(table(["engine", "trials", "seconds", "trials/s", "RHS evals / trial"], [
        ["naive reference", n_ref, f"{t_ref:.2f}", f"{rate_ref:.3f}", f"{np.mean(nfev):,.0f}"],
        ["batch, run_batch in-process (section 1a)", args.trials, f"{inproc['t_batch']:.2f}",
         fmt_rate(rate_batch), ""],
    ]))
    print(table(["speed-up", "value", "target"], [
        ["run_batch in-process / reference", f"{rate_batch / rate_ref:,.0f}x", ">= 100x"],
        ["run_montecarlo workers=1 (wall) / reference", f"{mc[1]['trials'] / mc[1]['wall'] / rate_ref:,.0f}x", ""],
        ["run_montecarlo workers=2 (wall) / reference", f"{mc[2]['trials'] / mc[2]['wall'] / rate_ref:,.0f}x", ""],
    ]))
    print(table(["final-pose agreement, max |reference - batch|", "x", "y", "theta"], [
        [r, *(f"{v:.2e}" for v in diffs[r].max(axis=0))] for r in ROLES
    ]))
    print(f"    max over trials and components: {per_trial.max():.2e} (target 1e-6), worst trial index "
          f"{int(ref_trials.index[worst])}; trials above 1e-6: {int(np.sum(per_trial > 1e-6))} of {n_ref}; "
          f"exact-engine fallback among them: {int(np.sum(batch_ref.exact))}")
    sys.stdout.flush()

    # ---- 3. peak memory ------------------------------------------------------------------------
    section(f"3. Peak memory streaming {memory_trials:,} trials")
    if memory_trials <= 0:
        print("skipped (--memory-trials 0)")
    else:
        cmd = [sys.executable, os.path.abspath(__file__), "--memory-child", str(memory_trials),
               "--memory-workers", str(args.memory_workers), "--seed", str(args.seed)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"the memory run failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
        else:
            m = json.loads(proc.stdout.strip().splitlines()[-1])
            print(f"run_montecarlo, {m['workers']} workers, local backend, chunk_size {CHUNK}, in a fresh "
                  "child process (coordinator) with its worker pool:")
            print(table(["measure", "value"], [
                ["trials", f"{m['trials']:,}"],
                ["wall time (whole call)", f"{m['wall']:.1f} s ({m['trials'] / m['wall']:,.0f} trials/s)"],
                ["  of which chunks streamed (last chunk written at)", f"{m['streaming_seconds']:.1f} s"],
                ["  of which final summary (reads the store back)", f"{m['wall'] - m['streaming_seconds']:.1f} s"],
                ["coordinator RSS at start (after imports)", f"{m['rss_start_mb']:.0f} MB"],
                ["coordinator peak RSS while streaming (VmHWM at last chunk)", f"{m['hwm_streaming_mb']:.0f} MB"],
                ["coordinator RSS at last chunk", f"{m['rss_last_chunk_mb']:.0f} MB"],
                ["coordinator peak RSS, whole run (RUSAGE_SELF ru_maxrss)", f"{m['self_maxrss_mb']:.0f} MB"],
                ["largest worker peak RSS (RUSAGE_CHILDREN ru_maxrss)", f"{m['children_maxrss_mb']:.0f} MB"],
                ["bound on the sum while streaming: coordinator + workers x largest",
                 f"{m['hwm_streaming_mb'] + m['workers'] * m['children_maxrss_mb']:.0f} MB"],
                ["target", "< 500 MB"],
                ["SQLite store on disk", f"{m['db_bytes'] / 2**20:.0f} MB"],
                ["CPU seconds coordinator / workers", f"{m['self_cpu_s']:.1f} / {m['children_cpu_s']:.1f} "
                 f"(workers busy {m['children_cpu_s'] / (m['workers'] * m['streaming_seconds']):.0%} of "
                 f"{m['workers']} x streaming time)"],
                ["load average at the end (1 / 5 / 15 min)", " / ".join(f"{x:.2f}" for x in m["loadavg_end"])],
                ["exact-engine fallback", f"{m['exact']} ({m['exact'] / m['trials']:.4%})"],
                ["success rate", f"{m['success_rate']:.3%}"],
            ]))
            print("    RUSAGE_CHILDREN ru_maxrss is the peak of the largest reaped child (a pool worker), not a sum; "
                  "the pool is shut down before the final summary, so the coordinator's whole-run peak, when above "
                  "its streaming peak, is reached with no worker alive")
            tl = m["timeline"]
            rows = [[f"{n:,}", f"{t:.1f}", fmt_rate(n / t), f"{rss:.0f}"] for n, t, rss in tl]
            print("coordinator while streaming:")
            print(table(["trials written", "seconds", "trials/s so far", "coordinator RSS MB"], rows))
            if len(tl) >= 2 and tl[-1][0] > tl[0][0]:
                (n_a, t_a, r_a), (n_b, t_b, r_b) = tl[0], tl[-1]
                print(f"    steady-state rate {((n_b - n_a) / (t_b - t_a)):,.0f} trials/s (first chunk after "
                      f"{m['first_chunk_seconds']:.1f} s); coordinator RSS growth "
                      f"{(r_b - r_a) * 2**20 / (n_b - n_a):,.0f} bytes per trial while streaming")
    sys.stdout.flush()

    # ---- 4. scaling ----------------------------------------------------------------------------
    section("4. Scaling")
    ns = [100, 1_000, 10_000] + ([] if args.quick else [100_000])
    rows = []
    for n in ns:
        if n == args.trials:
            r, note = inproc, "section 1a"
        else:
            r, note = run_inprocess(problem, plan, spec, n, min(n, CHUNK), start=0), ""
        rows.append([f"{n:,}", min(n, CHUNK), fmt_rate(n / r["t_batch"]), fmt_rate(n / (r["t_batch"] + r["t_draw"])),
                     f"{r['t_batch']:.2f}", f"{r['exact']}", note])
    print(f"(a) throughput against N, in-process run_batch on chunks of min(N, {CHUNK})"
          + ("; 10^5 skipped (--quick)" if args.quick else "") + ":")
    print(table(["N", "chunk", "trials/s run_batch", "trials/s with draws", "seconds", "exact", ""], rows))
    rows = []
    n_block = 4_000
    for block in (100, 250, 500, 1_000, 2_000, 4_000):
        r = run_inprocess(problem, plan, spec, n_block, block, start=0)
        rows.append([block, f"{n_block:,}", fmt_rate(n_block / r["t_batch"]), f"{r['t_batch']:.2f}"])
    print(f"(b) throughput against the block size handed to run_batch ({n_block:,} trials):")
    print(table(["block", "trials", "trials/s run_batch", "seconds"], rows))
    print(f"(c) throughput against workers, run_montecarlo, {args.trials:,} trials (the runs of section 1b):")
    base = mc[1]["trials"] / mc[1]["wall"]
    rows = []
    for w, r in mc.items():
        rate = r["trials"] / r["wall"]
        rows.append([w, fmt_rate(rate), f"{rate / base:.2f}x", f"{rate / base / w:.0%}", fmt_rate(r["steady"]),
                     f"{r['steady'] / mc[1]['steady']:.2f}x", f"{r['steady'] / mc[1]['steady'] / w:.0%}"])
    print(table(["workers", "trials/s (wall)", "speed-up", "efficiency", "trials/s (steady)", "speed-up",
                 "efficiency"], rows))

    print(f"\ntotal benchmark time {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
