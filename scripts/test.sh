#!/usr/bin/env bash
# Runs every test of VTI on a fresh machine: installs what the tests need (Mesa's software
# Vulkan driver, so the WGSL kernels run on lavapipe; OpenSceneGraph's osgconv, which writes
# the OpenFlight files the reader is checked on; the iceoryx2 Python package for the Python
# client example; pycrg and numpy, the OpenCRG reference; rasterio, whose GDAL writes the
# GeoTIFF reference files; maturin, pytest, mujoco and matplotlib for the Python package and the
# vehicle example; fmpy, the FMI importer the wheel FMUs are checked with; rerun-sdk, which reads the
# recordings back), then format, lint, dependency-edge
# check and the workspace's tests. CI runs exactly this (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else "$@"; fi; }

need=()
for pkg in mesa-vulkan-drivers libvulkan1 libegl1 libegl-mesa0 libgl1-mesa-dri; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  echo "== installing ${need[*]}"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
fi
if ! command -v osgconv >/dev/null; then
  echo "== installing openscenegraph (osgconv writes the OpenFlight files the .flt reader is tested on)"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends openscenegraph >/dev/null
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
# A fresh clone gains nothing from incremental compilation, and its caches take gigabytes.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
if ! python3 -c 'import iceoryx2' 2>/dev/null; then
  echo "== installing the iceoryx2 Python package (for examples/python/wheel.py)"
  python3 -m pip install --quiet --disable-pip-version-check iceoryx2==0.10.0
fi
if ! python3 -c 'import pycrg, numpy' 2>/dev/null; then
  echo "== installing pycrg and numpy (the OpenCRG reference for the CRG reader's test)"
  python3 -m pip install --quiet --disable-pip-version-check pycrg==2.2.0 numpy
fi
if ! python3 -c 'import rasterio' 2>/dev/null; then
  echo "== installing rasterio (its bundled GDAL writes the GeoTIFFs the GeoTIFF reader is checked on)"
  python3 -m pip install --quiet --disable-pip-version-check rasterio==1.4.4
fi

if ! python3 -c 'import rerun, sys; sys.exit(rerun.__version__ != "0.36.3")' 2>/dev/null; then
  echo "== installing rerun-sdk 0.36.3 (reads back the recordings of vti run/serve --record; the version of the Rust SDK)"
  python3 -m pip install --quiet --disable-pip-version-check rerun-sdk==0.36.3
fi
if ! python3 -c 'import fmpy' 2>/dev/null; then
  echo "== installing fmpy (validates and simulates the wheel FMUs)"
  python3 -m pip install --quiet --disable-pip-version-check fmpy==0.3.32
fi
if ! python3 -c 'import maturin, pytest, mujoco, matplotlib' 2>/dev/null; then
  echo "== installing maturin (builds the vti Python package), pytest, mujoco and matplotlib (the vehicle example)"
  python3 -m pip install --quiet --disable-pip-version-check maturin==1.16.0 pytest mujoco==4.1.0 matplotlib numpy
fi

echo "== shared memory for the bus tests: $(df -h /dev/shm 2>/dev/null | awk 'NR==2 {print $2" total, "$4" free"}')"
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo doc -D warnings (every intra-doc link resolves: a moved module breaks them)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked
echo "== cargo check -p vti-cli --no-default-features (the README's first command builds vti without the viewer)"
cargo check -p vti-cli --no-default-features --locked
echo "== dependency edges (docs/ARCHITECTURE.md)"
python3 scripts/check_deps.py
echo "== cargo build -p vti-client -p vti-tire -p vti-fmu (the C APIs' and the FMU's shared libraries)"
cargo build --locked -p vti-client -p vti-tire -p vti-fmu
echo "== cargo test"
cargo test --workspace --locked "$@"
echo "== the vti Python package: maturin build, pip install, its tests, the MuJoCo vehicle's and the FMUs' (pytest)"
rm -rf target/wheels
(cd crates/vti-python && maturin build --locked --profile dev --out ../../target/wheels --quiet)
python3 -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps target/wheels/vti-*.whl
VTI_BIN="$PWD/target/debug/vti" python3 -m pytest -q -p no:cacheprovider crates/vti-python/tests crates/vti-fmu/tests
