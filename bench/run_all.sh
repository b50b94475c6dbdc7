#!/bin/bash
# Run every benchmark on one frozen copy of refdem (the library is edited while we measure).
#   bash bench/run_all.sh            # full runs (~30-40 minutes on the 2-core machine)
#   bash bench/run_all.sh --quick    # smoke test
# Optional: OPENBLAS_DIR=/path/with/libblas.so.3 to also time CHOLMOD against OpenBLAS.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
snapshot="$(mktemp -d /tmp/refdem-bench-XXXXXX)"
cp -r "$here/../refdem" "$snapshot/refdem"
find "$snapshot" -name "__pycache__" -prune -exec rm -rf {} +
export REFDEM_PATH="$snapshot"
echo "refdem snapshot: $snapshot ($(date -u +%H:%M:%S))"
extra=()
if [[ -n "${OPENBLAS_DIR:-}" ]]; then extra=(--openblas "$OPENBLAS_DIR"); fi
python "$here/profile_pipeline.py" "$@"
python "$here/bench_solvers.py" "$@" "${extra[@]}"
python "$here/bench_pipeline.py" "$@"
echo "done ($(date -u +%H:%M:%S))"
