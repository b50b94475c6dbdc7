#!/usr/bin/env bash
# The README's test command (.ci/run = make test) from fresh clones of HEAD, under other
# thread counts, BLAS kernels, numpy SIMD loops, CPU counts, paths and locales: the table of
# docs/reliability.md, "CI on any machine".  Each variant runs in its own clean clone, one
# after the other (about 6-10 minutes each on 2 cores); the summary line of each run goes to
# stdout, the full logs to $LOGS.  setup.sh re-installs refdem editable from each clone, so
# the last step points the installation back at this checkout.
#
#   bash scripts/ci_variants.sh [VARIANT ...]     (default: all; names as below)
set -uo pipefail
HERE="$(cd "$(dirname "$0")/.." && pwd)"
LOGS="${LOGS:-$(mktemp -d /tmp/refdem-ci-variants.XXXX)}"
declare -A ENVS=(
  [default]=""
  [one-thread-katmai]="REFDEM_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 OPENBLAS_CORETYPE=Prescott PYTHONHASHSEED=123 TZ=Pacific/Auckland LANG=C.UTF-8"
  [one-cpu-four-threads]="REFDEM_NUM_THREADS=4 OMP_NUM_THREADS=4 OPENBLAS_NUM_THREADS=4 PYTHONHASHSEED=7"
  [no-avx2-sandybridge]="NPY_DISABLE_CPU_FEATURES='X86_V3 X86_V4 AVX512_ICL' OPENBLAS_CORETYPE=Sandybridge"
)
declare -A WRAP=([one-cpu-four-threads]="taskset -c 0")
declare -A UMASK=([one-thread-katmai]=077)
declare -A SPACE=([one-cpu-four-threads]=" with spaces")
variants=("$@")
[ ${#variants[@]} -eq 0 ] && variants=(default one-thread-katmai one-cpu-four-threads no-avx2-sandybridge)
status=0
for name in "${variants[@]}"; do
  [ -v "ENVS[$name]" ] || { echo "unknown variant $name" >&2; exit 2; }
  clone="$(mktemp -d /tmp/refdem-ci.XXXX)/clone${SPACE[$name]:-}"
  git clone -q "$HERE" "$clone"
  start=$(date +%s)
  ( cd "$clone" && umask "${UMASK[$name]:-022}" &&
    eval "env ${ENVS[$name]} ${WRAP[$name]:-} bash .ci/run" ) > "$LOGS/$name.log" 2>&1
  code=$?
  [ $code -eq 0 ] || status=1
  line=$(grep -E "passed|failed" "$LOGS/$name.log" | tail -1)
  echo "| $name | $(git -C "$clone" rev-parse --short HEAD) | exit $code | ${line//=/} | $(( $(date +%s) - start )) s |"
done
pip install -q -e "$HERE" --no-deps >/dev/null 2>&1
echo "logs: $LOGS" >&2
exit $status
