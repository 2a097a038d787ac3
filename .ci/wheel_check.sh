#!/usr/bin/env bash
# The wheel as a user gets it: each install into a fresh virtual environment, never -e.
#   1. runtime only: torch absent, `bislim6d predict` end to end on the example images
#      with the shipped model, and each training command refused in one line;
#   2. with the [train] extra (torch==2.13.0, a CPU build on this machine's disk): every
#      module imports and the training commands answer --help;
#   3. every network trains two steps of configs/smoke.yaml and exports with [train], and
#      the runtime-only install runs `predict` on the export; bislim also with the direct
#      pose channels (format 2), predicted with --pose direct.
# --no-compile: bytecode is written on import instead (torch alone has thousands of files).
# Usage: .ci/wheel_check.sh dist/bislim6d-*.whl   (PYTHON picks the interpreter)
set -euo pipefail

wheel=$(realpath "${1:?usage: $0 WHEEL}")
repo=$(realpath "$(dirname "$0")/..")
python=${PYTHON:-python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" # nothing from the checkout can be imported from here

echo "wheel check: runtime install of $(basename "$wheel")"
"$python" -m venv runtime
runtime/bin/pip install -q --no-compile "$wheel"
runtime/bin/python -c "
import importlib.util, sys
sys.exit('torch is installed with the runtime' if importlib.util.find_spec('torch') else 0)"
runtime/bin/bislim6d --help >help.txt
grep -q "^  train " help.txt # listed, though its extra is missing
runtime/bin/bislim6d predict "$repo/models/bislim6d_lmo_lite0_dev100_int8.onnx" \
    "$repo/examples/lmo_synth/test/000000/rgb" --out predict --no-save-images
rows=$(($(wc -l <predict/results_bop.csv) - 1))
[ "$rows" -gt 0 ] || { echo "wheel check: predict wrote no detections" >&2; exit 1; }
for command in train export synth average threshold new-config; do
    expected="Error: bislim6d $command needs the training extra: pip install \"bislim6d[train]\""
    status=0
    output=$(runtime/bin/bislim6d "$command" 2>&1) || status=$?
    if [ "$status" -ne 2 ] || [ "$output" != "$expected" ]; then
        echo "wheel check: 'bislim6d $command' without the extra gave (exit $status):" >&2
        echo "$output" >&2
        exit 1
    fi
done

echo "wheel check: install of $(basename "$wheel")[train]"
"$python" -m venv train
train/bin/pip install -q --no-compile "$wheel[train]"
train/bin/python -c "
import importlib, pkgutil
import bislim6d.export, bislim6d.runtime
for package in (bislim6d.runtime, bislim6d.export):
    for module in pkgutil.walk_packages(package.__path__, package.__name__ + '.'):
        importlib.import_module(module.name)"
for command in train export synth average threshold new-config; do
    train/bin/bislim6d "$command" --help >/dev/null
done
train/bin/bislim6d new-config "$repo/examples/lmo_synth" starter.yaml --backbone cspdarknet \
    --input-size 192x256 >/dev/null # writes a config that loads as train loads it
networks=$(train/bin/python -c "from bislim6d.export.nn.model import NETWORKS; print(*NETWORKS)")
smoke() { # NAME POSE TRAINING-OPTION...: train, export, predict with --pose POSE
    local name=$1 pose=$2
    shift 2
    train/bin/bislim6d train "$repo/configs/smoke.yaml" "$@" --max-steps 2 --out "smoke-$name"
    train/bin/bislim6d export "smoke-$name/last.pt"
    runtime/bin/bislim6d predict "smoke-$name/smoke.onnx" --pose "$pose" \
        "$repo/examples/lmo_synth/test/000000/rgb" --out "predict-$name"
    images=$(find "predict-$name/json" -name '*.json' | wc -l)
    [ "$images" -eq 4 ] || { echo "wheel check: $name: $images results, want 4" >&2; exit 1; }
}
# The smoke runs go two at a time (each is mostly one core's work), their output in
# smoke-NAME.log, shown when one fails.
parallel=2
pending=()
finish_oldest() {
    local pid=${pending[0]%%:*} name=${pending[0]#*:}
    pending=("${pending[@]:1}")
    wait "$pid" || { echo "wheel check: $name failed:" >&2; cat "smoke-$name.log" >&2; exit 1; }
}
start_smoke() { # as smoke
    echo "wheel check: $1: train 2 steps of configs/smoke.yaml, export, predict --pose $2"
    smoke "$@" >"smoke-$1.log" 2>&1 &
    pending+=("$!:$1")
    if [ "${#pending[@]}" -ge "$parallel" ]; then finish_oldest; fi
}
for network in $networks; do
    start_smoke "$network" pnp --set "network=$network"
done
start_smoke bislim-direct direct --set network=bislim --set direct_pose=true
while [ "${#pending[@]}" -gt 0 ]; do finish_oldest; done
echo "wheel check: passed (predict found $rows detections; training commands answer --help;"
echo "  $networks and bislim with direct pose channels each trained, exported and ran in"
echo "  the runtime-only install)"
