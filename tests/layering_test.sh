#!/usr/bin/env bash
# The layering of the tree (README "Layout"), checked on the sources and on the binaries:
#   core (and its file readers, core/io) includes nothing of models, proto, server or client,
#   the pipeline (core/src) reads no files, and core starts no threads (training, which does,
#   lives in the training library);
#   the client includes nothing of models;
#   the server includes nothing of the training library;
#   gsh-server and gsh-client carry no training code (nm).
# Usage: layering_test.sh SOURCE_DIR [GSH_SERVER GSH_CLIENT GSH_TRAIN]
set -u
src=${1:?source dir}
server_bin=${2:-}
client_bin=${3:-}
train_bin=${4:-}
failures=0

models_headers='gsh/(bundle|classify|codebook_training|dataset|evaluation|feature_cache|linear_svm|svm_training|training)\.h'
training_public='gsh/(codebook_training|dataset|evaluation|feature_cache|linear_svm|svm_training|training)\.h'


# forbid_code DIRS REGEX WHAT: no line of the sources in DIRS matches REGEX.
forbid_code() {
  local dirs=$1 regex=$2 what=$3 hits
  # shellcheck disable=SC2086
  hits=$(grep -rnE --include='*.h' --include='*.cpp' "$regex" $dirs)
  if [ -n "$hits" ]; then
    echo "FAIL: $what"
    echo "$hits" | sed 's/^/  /'
    failures=$((failures + 1))
  else
    echo "ok:   $what"
  fi
}

# forbid DIRS PATTERN WHAT: no #include in DIRS matching PATTERN.
forbid() {
  forbid_code "$1" "^[[:space:]]*#[[:space:]]*include[[:space:]]*[<\"]($2)" "$3"
}

cd "$src" || exit 2
# Every private header of models/src is the training library's (the runtime, bundle.cpp and
# classify.cpp, includes none): the list is the directory, so a new one is covered too.
private_headers=$(find models/src -maxdepth 1 -name '*.h' -printf '%f\n' | sed 's/\./\\./' | paste -sd'|' -)
[ -n "$private_headers" ] || { echo "FAIL: no private headers found in models/src"; exit 1; }
training_headers="$training_public|$private_headers"
forbid "models/src/bundle.cpp models/src/classify.cpp" "$training_headers" \
  "the runtime library (bundle.cpp, classify.cpp) includes nothing of the training library"
forbid "core" "$models_headers|gsh/v1/|gsh/server/|gsh/client/|gsh/rpc\.h|grpc|spdlog" \
  "core includes nothing of models, proto, server, client, gRPC or logging"
forbid "core/src core/include" "gsh/io\.h|fstream|filesystem" "the pipeline (core/src, core/include) reads no files"
forbid "core" "thread|future" "core includes no thread library"
forbid_code "core" 'std::(j?thread|async)\b|pthread_create' "core starts no threads"
forbid "client" "$models_headers" "the client includes nothing of models"
forbid "server" "$training_headers" "the server includes nothing of the training library"

# Symbols only the training library defines (models/src/{training,evaluation,dataset,feature_cache,
# svm_training,linear_svm,codebook_training}.cpp).
training_symbols='gsh::TrainModel|gsh::RunProtocols?\b|gsh::ScanDataset|gsh::FeatureCache|gsh::SplitByInstance|gsh::TrainSvm|gsh::TrainLinearSvm|gsh::TrainCodebook|gsh::RefineCodebook|svm_train\b'

for bin in $server_bin $client_bin; do
  [ -x "$bin" ] || { echo "FAIL: $bin is not an executable"; failures=$((failures + 1)); continue; }
  count=$(nm -C "$bin" | grep -cE "$training_symbols")
  if [ "$count" -ne 0 ]; then
    echo "FAIL: $(basename "$bin") carries $count training symbols:"
    nm -C "$bin" | grep -E "$training_symbols" | head -5 | sed 's/^/  /'
    failures=$((failures + 1))
  else
    echo "ok:   $(basename "$bin") carries no training code ($(nm -C "$bin" | wc -l) symbols checked)"
  fi
done
# The symbol check must be able to fail: the trainer carries them.
if [ -n "$train_bin" ]; then
  if [ "$(nm -C "$train_bin" | grep -cE "$training_symbols")" -eq 0 ]; then
    echo "FAIL: the training symbols' pattern matches nothing in $(basename "$train_bin"): the check is broken"
    failures=$((failures + 1))
  fi
fi
exit $((failures > 0))
