#!/usr/bin/env bash
# Trains the bundled default model, models/default.gshm, from ../shared/data/psb-dev.
# GSH + ESF, kernel weights chosen by cross-validation: on the paper's protocols (README,
# "Results") it is ahead of ESF alone in (a), (b) and (c), and of every other model in (b) + (c),
# which weigh most (training on complete objects or other viewpoints than the queries'). The
# bundle carries the n_C = 7, B = 10 codebook its GSH needs (so the server also computes BOW and
# GFPFH on request) and an OOD calibration (threshold 0.95). The SVM is the linear path's
# one-vs-rest machines on the chi^2 kernel (--svm linear; README, "Training past one machine's
# kernel matrix"): on psb-dev ahead of libsvm's one-vs-one in (a), (c) and (d), level in (b), with
# fewer false `unknown`s on known classes. Its training views come from cameras level with the
# object as well as the paper's 30 and 60 degrees above it (--view-elevations; README "Viewpoints").
# Each view is the samples a depth camera sees of the mesh (gsh-train's --visibility mesh), with
# holes where a camera returns nothing (gsh-train's --view-holes 0.3; README "Holes").
# Usage: bash models/train_default.sh [extra gsh-train flags]   (after `make build`)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${GSH_PSB_DEV:-../shared/data/psb-dev}"
exec build/release/models/gsh-train --data "$data" --out models/default.gshm \
  --descriptor gsh,esf --with-codebook --types 7 --bins 10 --views both --points 2048 --view-noise 0.02 --view-elevations 0,30,60 --svm linear --seed 1 "$@"
