#!/usr/bin/env bash
# Times the PyTorch twin and fusenav's streaming step (full variant, batch 1,
# 2 threads each) in the same run, and prints both and their ratio; then
# fusenav's end-to-end rate (`fusenav run`: reading, decoding, preprocessing
# with the registration, the network, the output) against the twin's
# network alone; then an optimiser step of the training recipe at batch 16
# (`fusenav model train-step`, `torch_twin.py --train-step`) in samples/s, of
# single samples in both, and of runs of CONSECUTIVE (default 4) consecutive
# samples whose windows share frames, as the campaign's configs train.
#
#   bench/compare.sh            # from anywhere; needs PyTorch for ${PYTHON:-python3}
#   PYTHON=.venv/bin/python FUSENAV=target/release/fusenav bench/compare.sh
#   SEQUENCE=data/synth/sequences/09 bench/compare.sh
#
# fusenav's network figure is the "total (streaming step)" forward time
# (median of 100 repeats) that `fusenav model summary --variant full`
# prints; its end-to-end figure is the FPS `fusenav run` reports for
# SEQUENCE (default: the real raw fixture drive, 20 frames, 10 of warm-up:
# the first ten include the allocator's first-touch page faults).
set -eu

cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
fusenav=${FUSENAV:-target/release/fusenav}
threads=${THREADS:-2}
sequence=${SEQUENCE:-../shared/kitti/raw/2011_09_26/2011_09_26_drive_unknown_sync}
warmup=${WARMUP:-10}
consecutive=${CONSECUTIVE:-4}

if [ ! -x "$fusenav" ]; then
    echo "no $fusenav: build it first (cargo build --release)" >&2
    exit 1
fi

echo "== PyTorch twin (bench/torch_twin.py, $threads threads)"
torch_out=$("$python" bench/torch_twin.py --threads "$threads")
printf '%s\n' "$torch_out"
torch_json=$(printf '%s\n' "$torch_out" | tail -n 1)

echo "== fusenav model summary --variant full --repeats 100 --threads $threads"
fusenav_out=$("$fusenav" model summary --variant full --repeats 100 --threads "$threads")
printf '%s\n' "$fusenav_out"
# | total (streaming step) | parameters | forward (ms) | peak allocated (MB) |
fusenav_ms=$(printf '%s\n' "$fusenav_out" | awk -F'|' '/total \(streaming step\)/ { gsub(/ /, "", $4); print $4; exit }')
if [ -z "$fusenav_ms" ]; then
    echo "no 'total (streaming step)' row in fusenav's output" >&2
    exit 1
fi

echo "== fusenav run $sequence --warmup $warmup"
run_out=$("$fusenav" run "$sequence" --warmup "$warmup" --out "${TMPDIR:-/tmp}/fusenav-compare" 2>&1)
printf '%s\n' "$run_out" | tail -n 6
# "<n> frames: ... ; <fps> FPS (median), <secs> s"
fusenav_fps=$(printf '%s\n' "$run_out" | sed -n 's/.*; \([0-9.]*\) FPS (median).*/\1/p' | tail -n 1)
if [ -z "$fusenav_fps" ]; then
    echo "no FPS in fusenav run's summary" >&2
    exit 1
fi

# Training steps of single samples, then of runs, alternated between the two.
train_json=()
for runs_of in 1 "$consecutive"; do
    echo "== PyTorch twin, training step (bench/torch_twin.py --train-step --consecutive $runs_of, $threads threads)"
    out=$("$python" bench/torch_twin.py --threads "$threads" --train-step --consecutive "$runs_of")
    printf '%s\n' "$out"
    train_json+=("$(printf '%s\n' "$out" | tail -n 1)")
    echo "== fusenav model train-step --consecutive $runs_of --threads $threads"
    out=$("$fusenav" model train-step --consecutive "$runs_of" --threads "$threads")
    printf '%s\n' "$out"
    train_json+=("$(printf '%s\n' "$out" | tail -n 1)")
done

"$python" - "$torch_json" "$fusenav_ms" "$fusenav_fps" "${train_json[@]}" <<'EOF'
import json
import sys

torch = json.loads(sys.argv[1])
fusenav_ms = float(sys.argv[2])
fusenav_fps = float(sys.argv[3])
torch_single, fusenav_single, torch_train, fusenav_train = map(json.loads, sys.argv[4:8])
single_ratio = fusenav_single["samples_per_s"] / torch_single["torch_train_samples_per_s"]
train_ratio = fusenav_train["samples_per_s"] / torch_train["torch_train_samples_per_s"]
torch_fps = 1e3 / torch["torch_ms_median"]
print("== streaming step, batch 1")
print(f"fusenav (burn): {fusenav_ms:.2f} ms (median)")
print(f"PyTorch {torch['torch_version']}: {torch['torch_ms_median']:.2f} ms (median), "
      f"{torch['torch_ms_p90']:.2f} ms (p90)")
print(f"fusenav / PyTorch: {fusenav_ms / torch['torch_ms_median']:.2f}")
print("== end to end")
print(f"fusenav run: {fusenav_fps:.1f} FPS; the PyTorch twin's network alone: {torch_fps:.1f} FPS; "
      f"ratio {fusenav_fps / torch_fps:.2f}")
for name, f, t, ratio in [("single samples", fusenav_single, torch_single, single_ratio),
                          (f"runs of {torch_train['consecutive']}", fusenav_train, torch_train, train_ratio)]:
    print(f"== training step, batch {f['batch']}, {name}")
    print(f"fusenav: {f['samples_per_s']:.2f} samples/s; PyTorch: "
          f"{t['torch_train_samples_per_s']:.2f} samples/s; ratio {ratio:.2f}")
print(json.dumps({
    "fusenav_ms_median": fusenav_ms,
    **torch,
    "ratio_fusenav_over_torch": round(fusenav_ms / torch["torch_ms_median"], 3),
    "fusenav_end_to_end_fps": fusenav_fps,
    "torch_network_fps": round(torch_fps, 1),
    "ratio_end_to_end_fps_over_torch_network_fps": round(fusenav_fps / torch_fps, 3),
    "train_consecutive": torch_train["consecutive"],
    "fusenav_train_samples_per_s": round(fusenav_train["samples_per_s"], 3),
    "torch_train_samples_per_s": torch_train["torch_train_samples_per_s"],
    "ratio_train_samples_per_s_fusenav_over_torch": round(train_ratio, 3),
    "ratio_train_single_samples_per_s_fusenav_over_torch": round(single_ratio, 3),
}))
EOF
