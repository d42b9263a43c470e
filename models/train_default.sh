#!/usr/bin/env bash
# Trains the bundled default model, models/default.gshm, from ../shared/data/psb-dev.
# ESF alone: on the paper's protocols (README, "Results") it ties GSH+ESF when training and test
# views are alike and beats every other choice when they differ (protocol c). The codebook
# (n_C = 7, B = 10) is trained too, so the server can compute GSH descriptors on request.
# Usage: bash models/train_default.sh [extra gsh-train flags]   (after `make build`)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${GSH_PSB_DEV:-../shared/data/psb-dev}"
exec build/release/models/gsh-train --data "$data" --out models/default.gshm \
  --descriptor esf --with-codebook --types 7 --bins 10 --views both --points 2048 --seed 1 "$@"
