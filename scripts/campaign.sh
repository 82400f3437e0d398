#!/usr/bin/env bash
# The comparison campaign of issue 15: every model of Table I and of the
# ablation trained from scratch on the default generated dataset (data/synth)
# with the same recipe and budget (its config's), one run at a time: two
# trainings on 2 cores halve each other. A run resumes where it stopped, from
# runs/NAME or, on a fresh machine, from what `keep` committed to models/NAME.
#
#   scripts/campaign.sh [train]   train the queue in order, skipping finished runs;
#                                 a second one started beside trains the next run
#                                 that none trains (a step leaves a fifth to a third
#                                 of the 2 cores idle: bench/README.md)
#   scripts/campaign.sh keep      copy each run's best epoch to models/NAME with its
#                                 metrics.jsonl and curves.png, and a finished run's
#                                 last state.json (so a fresh machine skips it) or
#                                 an unfinished run's last checkpoint to models/NAME/resume
#
# FUSENAV names the binary (default target/release/fusenav).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${FUSENAV:-target/release/fusenav}

# name, config, seed[, from]; the full model three times for the spread
# over seeds. The first full model first: it is the shipped one, and its
# fusion weights show whether the reliability scoring works before the other
# runs use it. An entry with `from` starts from that run's best epoch: the
# calibration of a network's reliability scorers (configs/calibrate_reliability.toml),
# or a fine-tune.
queue=(
  "full-seed2024 train_full 2024"
  "lidar-only train_lidar_only 2024"
  "full-seed2024-calibrated calibrate_reliability 2024 full-seed2024"
  # The data with lights that change in front of the ego (2026-12-24): the
  # first two models fine-tuned on it, with the same budget, to measure
  # what the camera adds where only it sees the decision.
  "full-seed2024-lights train_full_finetune 2024 full-seed2024-calibrated"
  # The same fine-tune with a traffic-light head that reads the lamps
  # (crates/model/src/light_head.rs): does reading them stop the model at red?
  "full-seed2024-light-head train_full_lights_finetune 2024 full-seed2024-calibrated"
  "lidar-only-lights train_lidar_only_finetune 2024 lidar-only"
  "full-seed2024-lights-calibrated calibrate_reliability 2024 full-seed2024-lights"
  "camera-only train_camera_only 2024"
  "transfuser train_transfuser 2024"
  "full-seed1 train_full 1"
  "full-seed1-calibrated calibrate_reliability 1 full-seed1"
  "full-seed2 train_full 2"
  "full-seed2-calibrated calibrate_reliability 2 full-seed2"
  "no-transformer train_no_transformer 2024"
  "no-transformer-calibrated calibrate_reliability 2024 no-transformer"
  "plain-pointnet train_plain_pointnet 2024"
  "plain-pointnet-calibrated calibrate_reliability 2024 plain-pointnet"
  "fixed-fusion train_fixed_fusion 2024"
  "no-temporal train_no_temporal 2024"
  "no-temporal-calibrated calibrate_reliability 2024 no-temporal"
)
model_files=(config.json model.bpk network.json)

# True when the checkpoint state $1 has trained every epoch of the budget
# of the run config $2.
trained_all() {
  local state=$1 config=$2
  [ -f "$state" ] && [ -f "$config" ] || return 1
  local next max
  next=$(grep -o '"next_epoch": *[0-9]*' "$state" | grep -o '[0-9]*$')
  max=$(grep -o '^max_epochs = [0-9]*' "$config" | grep -o '[0-9]*$')
  [ "$next" -ge "$max" ] && ! grep -q '"epoch_in_progress": *{' "$state"
}

# True when the run at $1 has trained every epoch of its budget.
finished() {
  trained_all "$1/checkpoints/last/state.json" "$1/config.toml"
}

# True when the queue's run $1 is done: here, or on a fresh machine as
# `keep` saw it finished.
done_run() {
  local entry name config
  for entry in "${queue[@]}"; do
    read -r name config _ _ <<<"$entry"
    [ "$name" = "$1" ] || continue
    if [ -d "runs/$name" ]; then
      finished "runs/$name"
    else
      trained_all "models/$name/state.json" "configs/$config.toml"
    fi
    return
  done
  return 1
}

# Train the queue's run $1 (config $2, seed $3, from $4) unless it is done,
# or another campaign holds its lock (runs/NAME.lock, held by the trainer
# while it runs).
train_run() {
  local name=$1 config=$2 seed=$3 from=$4
  local run=runs/$name
  exec 9>"runs/$name.lock"
  flock -n 9 || return 0
  done_run "$name" && { exec 9>&-; return 0; }
  if [ ! -d "$run/checkpoints/last" ] && [ -d "models/$name/resume" ]; then
    mkdir -p "$run/checkpoints"
    cp -r "models/$name/resume" "$run/checkpoints/last"
    if [ -f "models/$name/metrics.jsonl" ]; then
      mkdir -p "$run/checkpoints/best"
      for f in "${model_files[@]}"; do cp "models/$name/$f" "$run/checkpoints/best/"; done
      cp "models/$name/metrics.jsonl" "$run/"
    fi
  fi
  # Every run registers the same frames of the same data: a new run starts
  # from the motions an earlier one saved (the trainer ignores them if
  # its registration differs).
  local motions
  motions=$(ls -t runs/*/motions.json 2>/dev/null | head -n 1 || true)
  if [ ! -f "$run/motions.json" ] && [ -n "$motions" ]; then
    mkdir -p "$run" && cp "$motions" "$run/motions.json"
  fi
  local start=()
  if [ -d "$run/checkpoints/last" ]; then
    start=(--resume)
  elif [ -n "$from" ]; then
    local init=runs/$from/checkpoints/best
    [ -d "$init" ] || init=models/$from
    start=(--init-from "$init")
  fi
  echo "$(date -u +%FT%TZ) $name: training" >&2
  "$bin" train --config "configs/$config.toml" --run "$run" --seed "$seed" "${start[@]}" \
    >>"$run.log" 2>&1
  exec 9>&-
}

# True while another campaign trains the queue's run $1.
in_training() {
  local held
  exec {held}>"runs/$1.lock"
  if flock -n "$held"; then
    exec {held}>&-
    return 1
  fi
  exec {held}>&-
}

train() {
  mkdir -p runs
  [ -x "$bin" ] || cargo build --release --locked
  while :; do
    local waiting=0 entry name config seed from
    for entry in "${queue[@]}"; do
      read -r name config seed from <<<"$entry"
      # A calibration waits for the run it starts from.
      if [ -n "$from" ] && ! done_run "$from"; then
        in_training "$from" && waiting=1
        continue
      fi
      train_run "$name" "$config" "$seed" "$from"
    done
    [ "$waiting" = 1 ] || break
    sleep 60
  done
}

keep() {
  for entry in "${queue[@]}"; do
    read -r name _ _ _ <<<"$entry"
    local run=runs/$name model=models/$name
    [ -d "$run/checkpoints/last" ] || continue
    mkdir -p "$model"
    # Within its first epoch a run has no best epoch yet, only its checkpoint.
    if [ -d "$run/checkpoints/best" ]; then
      for f in "${model_files[@]}"; do cp "$run/checkpoints/best/$f" "$model/"; done
      cp "$run/metrics.jsonl" "$run/curves.png" "$model/"
    fi
    rm -rf "$model/resume" "$model/state.json"
    if finished "$run"; then
      cp "$run/checkpoints/last/state.json" "$model/"
    else
      # A training beside may swap a new checkpoint in meanwhile: copy again
      # until one checkpoint came over whole.
      local last=$run/checkpoints/last
      until before=$(cat "$last/state.json" 2>/dev/null) && mkdir -p "$model/resume" \
        && cp "$last"/* "$model/resume/" 2>/dev/null \
        && [ "$before" = "$(cat "$last/state.json" 2>/dev/null)" ] \
        && [ "$before" = "$(cat "$model/resume/state.json")" ]; do
        rm -rf "$model/resume"
        sleep 2
      done
    fi
    echo "kept $run in $model" >&2
  done
}

main() {
  case ${1:-train} in
    train) train ;;
    keep) keep ;;
    *) echo "usage: scripts/campaign.sh [train|keep]" >&2; exit 2 ;;
  esac
}

# One line, read whole before it runs, and nothing after it is read: a
# campaign that trains for hours is not changed by edits to this file.
main "$@"; exit
