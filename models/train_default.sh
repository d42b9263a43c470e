#!/usr/bin/env bash
# Trains the bundled default model, models/default.gshm, from ../shared/data/psb-dev.
# ESF alone: on the paper's protocols (README, "Results") it is the best when the training data is
# complete objects and the queries partial views (protocol c); GSH+ESF leads by 2 points where
# views are alike. The bundle carries an OOD calibration (threshold 0.95). The codebook
# (n_C = 7, B = 10) is trained too, so the server can compute GSH descriptors on request.
# Usage: bash models/train_default.sh [extra gsh-train flags]   (after `make build`)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${GSH_PSB_DEV:-../shared/data/psb-dev}"
exec build/release/models/gsh-train --data "$data" --out models/default.gshm \
  --descriptor esf --with-codebook --types 7 --bins 10 --views both --points 2048 --seed 1 "$@"
