# The planning benchmark of benchmarks/bench_planner.py, as an `arcnav eval` sweep (paths relative to this file).
#   arcnav eval benchmarks/specs/planner.yaml --out /tmp/arcnav-bench/planner.parquet --workers 2
#   python benchmarks/bench_planner.py --no-run      # the benchmark's figures of that table
# or `python benchmarks/bench_planner.py [--queries N --sample K ...]`, which writes this spec with its
# settings beside the table and runs it.
format: arcnav.eval
version: 1
name: bench-planner
kind: plan
maps:                             # the issue's goals: two Moving AI street maps at 0.5 m/cell
  - ../../../shared/maps-real/Berlin_0_256.map
  - ../../../shared/maps-real/Denver_1_256.map
resolution_m: 0.5
queries: 50                       # .scen queries of 8-40 m (8-connected optimal), where the robot fits, spread by length
min_length_m: 8
max_length_m: 40
libraries: [default]
seeds: 0                          # the sampling planners' seed
time_limit_s: 5
tasks:
  # 1. every planner (default weight 1.5, risk 0) on every query
  - planners: [lattice, ompl-rrt, ompl-kpiece, ompl-est, ompl-rrtconnect, ompl-rrtstar]
  # 2. on a sample of the queries: the weight-1 search (the cost the default's weight gives up), 60 s limit
  - {planners: [lattice], queries: 10, weight: 1.0, time_limit_s: 60}
  # 3. the same sample at risk margin K = 0..3 (K = 0 is the default, the pair of 2.)
  - {planners: [lattice], queries: 10, risk: [0, 1, 2, 3]}
