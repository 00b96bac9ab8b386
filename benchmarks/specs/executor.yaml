# The closed-loop benchmark of benchmarks/bench_executor.py, as an `arcnav eval` sweep (paths relative to this file).
#   arcnav eval benchmarks/specs/executor.yaml --out /tmp/arcnav-bench/executor.parquet --workers 2
#   python benchmarks/bench_executor.py --no-run     # the benchmark's figures of that table
# or `python benchmarks/bench_executor.py [--seeds N --turn-scale F ...]`, which writes this spec with its
# settings beside the table and runs it.
format: arcnav.eval
version: 1
name: bench-executor
kind: run
maps: [../../maps/*.yaml]         # every shipped scenario; the true world is the planning map
planners: [lattice]
libraries: [default]
robots: [sim]                     # library sigma x noise per cycle, turning turn_scale x what the library says
seeds: 0-19
modes: [open, closed]             # the plan's controls replayed, observations ignored; the closed loop
turn_scale: 1.2
noise: 1.0
tracker: true                     # 1 cm / 1 deg pose observations
time_limit_s: 5
max_cycles: 400
