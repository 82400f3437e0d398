#!/usr/bin/env bash
# Times the PyTorch twin and fusenav's streaming step (full variant, batch 1,
# 2 threads each) in the same run, and prints both and their ratio.
#
#   bench/compare.sh            # from anywhere; needs PyTorch for ${PYTHON:-python3}
#   PYTHON=.venv/bin/python FUSENAV=target/release/fusenav bench/compare.sh
#
# fusenav's figure is the "total (streaming step)" forward time (median of
# 100 repeats) that `fusenav model summary --variant full` prints.
set -eu

cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
fusenav=${FUSENAV:-target/release/fusenav}
threads=${THREADS:-2}

if [ ! -x "$fusenav" ]; then
    echo "no $fusenav: build it first (cargo build --release)" >&2
    exit 1
fi

echo "== PyTorch twin (bench/torch_twin.py, $threads threads)"
torch_out=$("$python" bench/torch_twin.py --threads "$threads")
printf '%s\n' "$torch_out"
torch_json=$(printf '%s\n' "$torch_out" | tail -n 1)

echo "== fusenav model summary --variant full --repeats 100 (RAYON_NUM_THREADS=$threads)"
fusenav_out=$(RAYON_NUM_THREADS=$threads "$fusenav" model summary --variant full --repeats 100)
printf '%s\n' "$fusenav_out"
# | total (streaming step) | parameters | forward (ms) | peak allocated (MB) |
fusenav_ms=$(printf '%s\n' "$fusenav_out" | awk -F'|' '/total \(streaming step\)/ { gsub(/ /, "", $4); print $4; exit }')
if [ -z "$fusenav_ms" ]; then
    echo "no 'total (streaming step)' row in fusenav's output" >&2
    exit 1
fi

"$python" - "$torch_json" "$fusenav_ms" <<'EOF'
import json
import sys

torch = json.loads(sys.argv[1])
fusenav_ms = float(sys.argv[2])
print("== streaming step, batch 1")
print(f"fusenav (burn): {fusenav_ms:.2f} ms (median)")
print(f"PyTorch {torch['torch_version']}: {torch['torch_ms_median']:.2f} ms (median), "
      f"{torch['torch_ms_p90']:.2f} ms (p90)")
print(f"fusenav / PyTorch: {fusenav_ms / torch['torch_ms_median']:.2f}")
print(json.dumps({
    "fusenav_ms_median": fusenav_ms,
    **torch,
    "ratio_fusenav_over_torch": round(fusenav_ms / torch["torch_ms_median"], 3),
}))
EOF
