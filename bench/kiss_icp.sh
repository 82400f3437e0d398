#!/usr/bin/env bash
# fusenav's ego-motion on a real raw KITTI drive against KISS-ICP 1.3.0
# (PyPI `kiss-icp`, default configuration), as issue 15 asks; not in CI.
#
#   bench/kiss_icp.sh                       # the fixture drive, models/full
#   DRIVE=path/to/2011_09_26_drive_0001_sync MODEL=models/full bench/kiss_icp.sh
#
# KISS-ICP is installed into target/kiss-icp-venv on the first run. The last
# line is the JSON of bench/kiss_icp_compare.py.
set -eu

cd "$(dirname "$0")/.."
drive=${DRIVE:-../shared/kitti/raw/2011_09_26/2011_09_26_drive_unknown_sync}
fusenav=${FUSENAV:-target/release/fusenav}
model=${MODEL:-models/full}
venv=target/kiss-icp-venv

if [ ! -x "$fusenav" ]; then
    echo "no $fusenav: build it first (cargo build --release)" >&2
    exit 1
fi
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet kiss-icp==1.3.0
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$fusenav" run "$drive" --model "$model" --out "$out" --warmup 2 >/dev/null
"$venv/bin/python" bench/kiss_icp_compare.py "$drive" "$out/trajectory.txt"
