#!/usr/bin/env bash
# SAC against stable-baselines3, update by update (issue 16). Not part of CI.
#
#   bash scripts/sb3_crosscheck/run.sh [--updates N] [--seed S]
#
# Makes target/sb3-venv (torch CPU, stable-baselines3, safetensors, pinned),
# runs mes-sac's example on Pendulum-v1 data and on random data, replays
# each in SB3 (crosscheck.py; the V-net variant in hand-written torch,
# vnet.py), and copies the reports
# and drift summaries to docs/results/sb3_crosscheck/<data>/. Exits non-zero
# when a comparison is beyond its float32 tolerance. Single-threaded.
set -euo pipefail
cd "$(dirname "$0")/../.."

VENV=target/sb3-venv
TORCH=2.15.0
SB3=2.9.2
SAFETENSORS=0.8.0
NUMPY=2.4.6
GYMNASIUM=1.4.0
PY=$VENV/bin/python

pinned() {
    "$PY" - <<PYEOF 2>/dev/null
import torch, stable_baselines3, safetensors, numpy, gymnasium
assert torch.__version__.split("+")[0] == "$TORCH", torch.__version__
assert stable_baselines3.__version__ == "$SB3" and safetensors.__version__ == "$SAFETENSORS"
assert numpy.__version__ == "$NUMPY" and gymnasium.__version__ == "$GYMNASIUM"
PYEOF
}

if ! [ -x "$PY" ] || ! pinned; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q --upgrade pip
    # The CPU-only wheel first; where that index is unreachable, PyPI's
    # default wheel (it pulls the CUDA libraries, about 5 GB, unused here).
    if ! "$VENV/bin/pip" install -q --timeout 15 --retries 1 "torch==$TORCH" \
        --index-url https://download.pytorch.org/whl/cpu; then
        echo "CPU wheel index unreachable: installing torch $TORCH from PyPI" >&2
        "$VENV/bin/pip" install -q "torch==$TORCH"
    fi
    "$VENV/bin/pip" install -q "stable-baselines3==$SB3" "safetensors==$SAFETENSORS" \
        "numpy==$NUMPY" "gymnasium==$GYMNASIUM"
    pinned
fi

export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-1} cargo build --release -q -p mes-sac --example sb3_crosscheck

status=0
for data in pendulum random; do
    out=target/sb3-crosscheck/$data
    rm -rf "$out"
    target/release/examples/sb3_crosscheck --data "$data" --out "$out" "$@"
    "$PY" scripts/sb3_crosscheck/crosscheck.py "$out" | tee "$out/report.txt" || status=1
    "$PY" scripts/sb3_crosscheck/crosscheck.py --sb3-logprob "$out" > "$out/report-sb3-logprob.txt"
    # The paper's V-net variant, which SB3 lacks, against hand-written torch.
    vout=target/sb3-crosscheck/vnet-$data
    rm -rf "$vout"
    target/release/examples/sb3_crosscheck --variant value-net --data "$data" --out "$vout" "$@"
    "$PY" scripts/sb3_crosscheck/vnet.py "$vout" | tee "$out/report-vnet.txt" || status=1
    keep=docs/results/sb3_crosscheck/$data
    mkdir -p "$keep"
    cp "$out"/{config.json,ours.csv,summary.csv,report.txt,report-sb3-logprob.txt,report-vnet.txt} "$keep/"
done
exit $status
