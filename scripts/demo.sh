#!/usr/bin/env bash
# The main job on a fresh machine: installs what is missing, builds, and runs SparseWorld end to end on
# the embedded synthetic default. Stages that exist today are run; see docs/ for each command.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
"$ROOT/scripts/install_deps.sh"
"$ROOT/scripts/build.sh"
BIN="${SW_BUILD_DIR:-$ROOT/build}/sparseworld"
"$BIN" --help
"$BIN" config show --config "$ROOT/configs/tiny.yaml" > /dev/null
echo "demo: resolved tiny config hash $("$BIN" config show --config "$ROOT/configs/tiny.yaml" --hash)"
