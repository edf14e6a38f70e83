"""The benchmark of the MPC solve as code (benchmarks/mpc_solve.py is its command line).

Each part of a section is a function returning a typed record (:mod:`.records`); the parameters are data
(:mod:`.budget`), so are the targets (:mod:`.targets`); :mod:`.report` prints the table and :mod:`.bench_json`
writes and reads bench.json.

    budget.py          Budget, FULL, QUICK, SOLVERS, SECTIONS
    records.py         the records: SolveStats, ClosedLoopTiming, LoopComparison, GrowthSeries, TargetVerdict, ...
    programs.py        the scenario's program with another solver or mpc fields, the benchmark's warm start
    loops.py           the paper's closed loops: project (Drake diagram), literal (ReferenceLoop), reference accuracy
    warm_start.py      warm against cold starts on the project loop's inputs
    growth.py          growth with the horizon N and with the number of points
    safety.py          keep-out between samples, passive safety, the fallback re-check
    paper.py           the paper section: the parts above in order
    geometry.py        the geometry section: camera.yaml and sunlit.yaml
    scenario_timing.py the closed loop of any scenario file, per solver
    targets.py         the targets table and judge()
    report.py          the printed table
    bench_json.py      bench.json out and back
    run.py             run_benchmark, run_scenario_timing
"""
