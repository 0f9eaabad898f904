#!/usr/bin/env bash
# The GPU benchmark in one short call on a machine with a GPU (the `device` tool's machine):
# W1 and WS on every backend, the GPU among them, and WR (bench-rt) on the GPU backend, written
# to $OUT (default out/gpu-bench).
# The device machine reaches no registry, so bring the release binary built here:
#   cargo build --release -p vti-cli && strip -o target/vti-bench target/release/vti
# then carry target/vti-bench (the unstripped binary is over the 64 MiB carry limit) and set
# VTI_BIN=target/vti-bench;
# and, where the machine lacks a Vulkan loader, the .gl/*.deb packages its README names.
set -euo pipefail
cd "$(dirname "$0")/.."
for f in .gl/*.deb; do
  [ -e "$f" ] && dpkg -x "$f" /
done
command -v ldconfig >/dev/null && ldconfig || true
if [ ! -e /usr/share/vulkan/icd.d/nvidia_icd.json ] && [ -e /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ]; then
  export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
BIN="${VTI_BIN:-target/release/vti}"
[ -x "$BIN" ] || cargo build --release -p vti-cli
command -v nvidia-smi >/dev/null && nvidia-smi -L || true
OUT="${OUT:-out/gpu-bench}"
mkdir -p "$OUT"
"$BIN" --log info bench --backend gpu --workload w1,ws --ticks 100 --ws-ticks 30 --out "$OUT" 2>&1 | tee "$OUT/bench.txt"
# WR on the GPU backend: the soil worker steps on the device; 20 s per wheel count keeps the
# call short (BENCHMARKS.md's CPU runs are 60 s).
"$BIN" --log info bench-rt --backend gpu --seconds "${WR_SECONDS:-20}" --wheels 4,8 --out "$OUT/bench-rt" 2>&1 | tee "$OUT/bench-rt.txt"
