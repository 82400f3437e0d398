#!/usr/bin/env bash
# Disk bytes a short fine-tune reads with the plain shuffle and with the block
# shuffle (`[recipe] shuffle_block`), each from a dropped page cache (needs
# root). Bytes, not seconds: they do not depend on what else the machine runs.
#   bench/shuffle_io.sh [SAMPLES] [BLOCK]   (defaults 800 and 32; run from the repository root)
set -euo pipefail
samples=${1:-800}
block=${2:-32}
bin=target/release/fusenav
[ -x "$bin" ] || cargo build --release --locked
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for b in 1 "$block"; do
  sed "s/^workers = 2$/workers = 2\nmax_train_samples = $samples\nmax_val_samples = 32\nshuffle_block = $b/" \
    configs/train_full_finetune.toml > "$work/train.toml"
  sync
  echo 1 > /proc/sys/vm/drop_caches
  "$bin" train --config "$work/train.toml" --run "$work/run$b" --init-from models/full --max-epochs 1 \
    > "$work/log$b" 2>&1 &
  pid=$!
  read_bytes=0
  while kill -0 "$pid" 2>/dev/null; do
    read_bytes=$(awk '/^read_bytes/ {print $2}' "/proc/$pid/io" 2>/dev/null || echo "$read_bytes")
    sleep 1
  done
  wait "$pid"
  rate=$(grep -o '"samples_per_sec":[0-9.]*' "$work/run$b/metrics.jsonl" | cut -d: -f2)
  wait_share=$(grep -o '"data_wait_share":[0-9.]*' "$work/run$b/metrics.jsonl" | cut -d: -f2)
  echo "{\"shuffle_block\": $b, \"samples\": $samples, \"disk_read_gb\": $(awk "BEGIN {print $read_bytes / 1e9}"), \"samples_per_s\": $rate, \"data_wait_share\": $wait_share}"
done
