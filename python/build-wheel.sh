#!/bin/sh
# Build the Python package as an abi3 wheel (CPython 3.9 and later) that carries the simrun command
# line, so that a Python user needs no Rust toolchain: `sh python/build-wheel.sh` from anywhere in
# the repository writes target/wheel-dist/simrun-<version>-cp39-abi3-<platform>.whl (the folder
# holds that wheel alone: `pip install ./python` leaves its own wheels in target/wheels).
#
# The wheel holds the native module (simrun._simrun, through maturin) and, as a wheel script,
# the `simrun` binary (built here, stripped of its debug information): pip installs it into the
# environment's bin folder, where simrun.envelope finds it (also when that folder is not on PATH).
# The package is staged in target/wheel-stage with the wheel's data folder added to its
# [tool.maturin] table, so that `pip install ./python` (which has no binary to carry) is unchanged.
# Needs cargo and maturin (`pip install maturin`; MATURIN= picks one); the installed wheel needs
# neither. The carried binary has every door (`--features full`: ONNX and the wgpu renderer).
set -eu
cd "$(dirname "$0")/.."
MATURIN=${MATURIN:-maturin}
# The command line to carry: SIMRUN_BIN when given (one built with the onnx and wgpu features, as
# `cargo test --release --workspace` builds target/release/simrun), else built here with them.
bin=${SIMRUN_BIN:-}
if [ -z "$bin" ]; then
  cargo build --release -p simrun --features full
  bin=target/release/simrun
fi
stage=target/wheel-stage
rm -rf "$stage"
mkdir -p "$stage/simrun.data/scripts"
cp -r python/simrun "$stage/"
find "$stage" -name __pycache__ -prune -exec rm -rf {} +
cp "$bin" "$stage/simrun.data/scripts/simrun"
strip "$stage/simrun.data/scripts/simrun" 2>/dev/null || true
# The manifest path from the stage, and the data folder ([tool.maturin] is the file's last table).
sed "s|^manifest-path = .*|manifest-path = \"$PWD/crates/python/Cargo.toml\"|" python/pyproject.toml \
  > "$stage/pyproject.toml"
printf 'data = "simrun.data"\n' >> "$stage/pyproject.toml"
dist=$PWD/target/wheel-dist
rm -rf "$dist"
(cd "$stage" && "$MATURIN" build --release --out "$dist")
ls "$dist"/simrun-*.whl
