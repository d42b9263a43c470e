#!/usr/bin/env bash
# Trains the bundled default model, models/default.gshm, from ../shared/data/psb-dev.
# Usage: bash models/train_default.sh [extra gsh-train flags]   (after `make build`)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${GSH_PSB_DEV:-../shared/data/psb-dev}"
exec build/release/models/gsh-train --data "$data" --out models/default.gshm \
  --descriptor gsh,esf --types 7 --bins 10 --views both --points 2048 --seed 1 "$@"
