#!/usr/bin/env bash
# Every benchmark, one after another (run it on a quiet machine): the figures in docs/.
cd "$(dirname "$0")/.." && mkdir -p out
set -x
export PYTHONPATH=.
date
.venv/bin/python benchmarks/bench_gcm.py --repeat 5 > out/bench_gcm.md 2>&1
.venv/bin/python benchmarks/bench_env.py --json out/bench_env.json > out/bench_env.md 2>&1
.venv/bin/python benchmarks/peer_ompl.py --scenario academic --seeds 10 --time-limit 60 --with-mono --out out/peer_ompl.json > out/peer_ompl.md 2>&1
.venv/bin/python benchmarks/paper_tables.py --seeds 10 --time-limit 60 --forest-seeds 3 --forest-time-limit 300 --out out/paper_tables.json > out/paper_tables.md 2>&1
date
.venv/bin/python benchmarks/bench_simplify.py --seeds 0-9 --json out/bench_simplify.json > out/bench_simplify.md 2>&1
.venv/bin/python benchmarks/bench_planar.py --seeds 10 --out out/bench_planar.json > out/bench_planar.md 2>&1
