"""The benchmark's printed table, from the records of a :class:`~.records.BenchmarkReport`."""

from __future__ import annotations

from drake_inspect.studies.benchmark.programs import APPROACH_END_S
from drake_inspect.studies.benchmark.records import (
    BenchmarkReport,
    ClosedLoopTiming,
    GeometrySection,
    PaperSection,
    ScenarioTiming,
    TargetVerdict,
)

VERDICT_WORDS = {True: "held", False: "MISSED", None: "not measured"}


def report_lines(report: BenchmarkReport) -> list[str]:
    """The table printed after a run: the machine, each section's measurements, every target's verdict."""
    m = report.machine
    lines = [f"CPU: {m.cpu} ({m.cpus} cpus), load average {m.load_average_start} -> {m.load_average_end}"]
    if report.paper is not None:
        lines += paper_lines(report.paper)
    if report.geometry is not None:
        lines += geometry_lines(report.geometry)
    if report.scenario is not None:
        lines += scenario_lines(report.scenario)
    if report.targets:
        lines += target_lines(report.targets)
    if report.quick:
        lines.append("quick budget: a smoke run on a few steps; its numbers and verdicts are not the measurement")
    return lines


def target_lines(verdicts: list[TargetVerdict]) -> list[str]:
    lines = [
        f"  {v.name}: {v.value:.3g} (target {v.comparison} {v.threshold:g}): {VERDICT_WORDS[v.held]}" for v in verdicts
    ]
    counts = {word: [v.name for v in verdicts if VERDICT_WORDS[v.held] == word] for word in VERDICT_WORDS.values()}
    summary = ", ".join(f"{len(names)} {word}" for word, names in counts.items())
    missed = f" (missed: {', '.join(counts['MISSED'])})" if counts["MISSED"] else ""
    return lines + [f"targets: {summary}{missed}"]


def closed_loop_header(title: str) -> list[str]:
    header = f"{title:<28}{'median ms':>10}{'p90 ms':>10}{'max ms':>10}{'its':>6}  status 1     inside r_min  plans"
    return ["", header, "-" * len(header)]


def closed_loop_lines(name: str, r: ClosedLoopTiming) -> list[str]:
    """One row of a closed-loop table, and a line for each way the run was unsafe or missed the inspection."""
    plans = ", ".join(f"{word} {count}" for word, count in r.plan_source_counts.items() if count)
    row = (
        f"{name:<28}{r.solve.median_ms:>10.1f}{r.solve.p90_ms:>10.1f}{r.solve.max_ms:>10.1f}"
        f"{r.solve.median_iterations:>6.0f}  {r.converged_share:>6.0%} of {r.solve.steps:<4} "
        f"{r.samples_inside_r_min:<12}  {plans}"
    )
    failures = [f"  UNSAFE: {f}" for f in r.safety_failures] + [
        f"  INSPECTION MISSED: {f}" for f in r.inspection_failures
    ]
    return [row, *failures]


def scenario_lines(timing: ScenarioTiming) -> list[str]:
    lines = [f"scenario {timing.path}: {timing.steps} steps, {timing.duration_s:g} s"]
    lines += closed_loop_header("closed loop")
    for solver, r in timing.loops.items():
        lines += closed_loop_lines(f"project {solver}", r)
    for solver, r in timing.loops.items():
        lines.append(
            f"{solver}: wall {r.closed_loop_wall_s:.2f} s (build {1e3 * r.build_s:.0f} ms before), "
            f"status {r.status_counts}, min distance samples / continuous {1e3 * r.min_distance_at_samples_km:.2f} / "
            f"{1e3 * r.min_distance_continuous_km:.2f} m"
        )
    return lines


def geometry_lines(geometry: GeometrySection) -> list[str]:
    lines = closed_loop_header("geometry closed loop")
    for name, scenario in geometry.scenarios.items():
        for solver, r in scenario.project.items():
            lines += closed_loop_lines(f"{name} project {solver}", r)
    for name, scenario in geometry.scenarios.items():
        literal = scenario.literal
        lines.append(
            f"{name} literal at {len(literal.steps)} steps {literal.steps} of the project snopt loop "
            f"(its median there {literal.project_snopt_loop_median_ms_at_these_steps:.1f} ms):"
        )
        for solver, r in literal.solvers.items():
            built, cold = r.per_step_with_build, r.value_comparison["project_snopt_cold"]
            warm = r.value_comparison["project_snopt_from_literal_plan"]
            lines.append(
                f"  {solver}: solve median / p90 / max {r.solve.median_ms:.0f} / {r.solve.p90_ms:.0f} / "
                f"{r.solve.max_ms:.0f} ms, "
                f"build + solve {built.median_ms:.0f} / {built.p90_ms:.0f} / {built.max_ms:.0f} ms, "
                f"{r.solve.median_iterations:.0f} its, status 1 at {r.status_counts['CONVERGED']}/{r.solve.steps}; "
                f"J* vs project snopt cold: max rel {cold.max_relative_difference:.1e} "
                f"(median {cold.median_relative_difference:.1e}) over {cold.steps_both_converged}; "
                f"from the literal's plan: max rel {warm.max_relative_difference:.1e} "
                f"(project cheaper by up to {warm.largest_project_improvement:.1e}) over {warm.steps_both_converged}"
            )
    growth = geometry.point_growth
    cells = ", ".join(
        f"a={row.size}: {row.solve.median_ms:.0f} ms ({row.status_counts['CONVERGED'] / row.solve.steps:.0%} status 1)"
        for row in growth.series.rows
    )
    lines.append(
        f"points, camera project snopt, median solve per step: {cells}; 98/8 x{growth.median_ratio_98_to_8:.1f}"
    )
    return lines


def paper_lines(paper: PaperSection) -> list[str]:
    header = f"{'closed loop':<22}{'median ms':>10}{'p90 ms':>9}{'max ms':>9}{'its':>6}{'wall s':>8}  converged/steps"
    lines = ["", f"paper: {paper.steps} steps", header, "-" * len(header)]
    rows = [
        (f"project {s}", r.run.solve, r.run.status_counts, r.run.closed_loop_wall_s) for s, r in paper.project.items()
    ]
    rows += [(f"literal {s}", r.solve, r.status_counts, r.closed_loop_wall_s) for s, r in paper.literal.items()]
    for name, solve, counts, wall in rows:
        lines.append(
            f"{name:<22}{solve.median_ms:>10.2f}{solve.p90_ms:>9.2f}{solve.max_ms:>9.2f}"
            f"{solve.median_iterations:>6.0f}{wall:>8.2f}  {counts['CONVERGED']}/{solve.steps}"
        )
    for solver, r in paper.literal.items():
        lines.append(f"literal {solver}, build + solve per step: median {r.per_step_with_build.median_ms:.1f} ms")
    for solver, r in paper.literal.items():
        for s, c in r.value_comparison.items():
            lines.append(
                f"J*: literal {solver} vs {s}: max rel diff {c.max_relative_difference:.2e} "
                f"(without S tr Gamma_0: {c.max_relative_difference_excluding_S_tr_Gamma0:.2e}), "
                f"max |du_0| {c.max_first_thrust_difference_N:.1e} N over {c.steps_both_converged} steps"
            )
    r = paper.reference_accuracy
    lines.append(
        f"J*: literal ipopt on the project snopt loop's inputs: max rel diff "
        f"{r.max_relative_difference:.2e} (median {r.median_relative_difference:.2e}; "
        f"J re-evaluated at the literal plans: {r.max_relative_difference_reevaluated:.2e}, "
        f"literal better by at most {r.largest_literal_improvement_reevaluated:.1e}), "
        f"max |du_0| {r.max_first_thrust_difference_N:.1e} N over {r.steps_both_converged}/{r.steps} steps"
    )
    for s, c in paper.literal["ipopt"].value_comparison.items():
        lines.append(f"speedup of {s} over literal ipopt on the literal loop's inputs: x{c.paired_median_speedup:.1f}")
    speedup = paper.speedup_project_snopt_vs_literal_ipopt
    lines.append(f"speedup of project snopt over literal ipopt, median per step: x{speedup:.1f}")
    r = paper.project["snopt"]
    repeats = ", ".join(f"{g:.0%}" for g in r.repeats_glue_fraction)
    lines.append(
        f"project snopt closed loop (median of {len(r.repeats_wall_s)} runs): solver {r.solver_fraction:.0%} "
        f"of wall, the rest {r.glue_fraction:.0%} (runs: {repeats}); diagram build {1e3 * r.run.build_s:.0f} ms "
        "before the clock starts"
    )
    for solver, r in paper.warm_versus_cold.items():
        starts = {"warm": r.warm, "cold": r.cold, "cold_zero_plan": r.cold_zero_plan}
        cells = ", ".join(
            f"{name} {s.solve.median_iterations:.0f} ({s.solve.median_ms:.1f} ms)" for name, s in starts.items()
        )
        ratios = f"x{r.warm_to_cold_median_iterations:.2f}, x{r.warm_to_cold_zero_plan_median_iterations:.2f}"
        ratios += f" (means x{r.warm_to_cold_mean_iterations:.2f})"
        phases = "; ".join(
            f"{phase} warm {m['warm']:.0f} vs cold {m['cold']:.0f}" for phase, m in r.median_iterations_by_phase.items()
        )
        lines.append(f"{solver} median iterations: {cells}; warm/cold {ratios}")
        lines.append(f"  by phase (approach: t < {APPROACH_END_S:.0f} s): {phases}")
    for name, series in paper.horizon_growth.items():
        cells = ", ".join(
            f"N={row.size}: {row.solve.median_ms:.1f} ms ({row.solve.median_ms / row.size:.2f}/stage, "
            f"{row.solve.median_iterations:.0f} its, {row.status_counts['CONVERGED']}/{row.solve.steps} converged)"
            for row in series.rows
        )
        exponents = (
            f"{series.growth_exponent:.2f} (per iteration {series.growth_exponent_per_iteration:.2f}, "
            f"converged steps {series.growth_exponent_converged_steps:.2f})"
        )
        lines.append(f"horizon {name}: {cells}; exponent {exponents}")
    for name, series in paper.point_growth.items():
        cells = ", ".join(
            f"a={row.size}: {row.median_call_ms:.1f} ms per call ({row.solve.median_ms:.1f} solving)"
            for row in series.rows
        )
        lines.append(
            f"points {name}: {cells}; exponent {series.growth_exponent:.2f} "
            f"(solver time {series.growth_exponent_solver_time:.2f})"
        )
    for name, r in paper.safety.runs.items():
        ratio = "" if r.variant == "paper" else f" (x{r.median_solve_ratio_to_paper:.2f} the paper's)"
        lines.append(
            f"safety {name}: median {r.solve.median_ms:.2f} ms{ratio}, p90 {r.solve.p90_ms:.1f} ms, "
            f"{r.solve.median_iterations:.0f} its, {r.runs} run(s); min distance samples / continuous "
            f"{1e3 * r.min_distance_at_samples_km:.2f} / {1e3 * r.min_distance_continuous_km:.2f} m; "
            f"delta-v {r.total_delta_v_m_s:.2f} m/s; status {r.status_counts}; plans {r.plan_source_counts}"
        )
    f = paper.safety.fallback_recheck
    lines.append(
        f"safety: fallback re-check per step median {f.median_us:.0f} us (max {f.max_us:.0f} us), "
        f"{f.fraction_of_median_solve:.1%} of the median solve"
    )
    return lines
