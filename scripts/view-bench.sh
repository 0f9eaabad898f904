#!/usr/bin/env bash
# The live view's cost on the paper's low-slip run (W1 scale): `vti run` with and without
# `--record`, alternating, in-process and over the bus, three rounds. Prints each run's wall
# time and its `view:` line (frames, and the run thread's time on them). BENCHMARKS.md keeps
# the figures. Needs a release build with the view: cargo build --release -p vti-cli
set -euo pipefail
cd "$(dirname "$0")/.."
vti=${VTI_BIN:-target/release/vti}
out=${1:-out/view-bench}
mkdir -p "$out"
for round in 1 2 3; do
  for where in in-process bus; do
    for view in off on; do
      args=(run config/paper-low-slip.toml --out "$out/$view-$where-$round")
      [ "$where" = in-process ] && args+=(--in-process)
      [ "$view" = on ] && args+=(--record "$out/$view-$where-$round.rrd")
      report=$("$vti" "${args[@]}" 2>&1)
      wall=$(grep -oE "time +[0-9.]+ s wall" <<<"$report" | grep -oE "[0-9.]+")
      echo "round $round, $where, view $view: ${wall} s wall $(grep 'view:' <<<"$report" || true)"
    done
  done
done
