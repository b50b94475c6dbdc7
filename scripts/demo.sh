#!/usr/bin/env bash
# The main job: install refdem, then run the paper's study on the bundled snapshots
# (kappa_eff, calibration on sample 2, validation on 1, 3, 4, ablations, figures).
# The output folder is refdem-paper/ (or refdem-paper-N when that one holds files);
# pass --out DIR to choose it.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -e .
refdem paper "$@"
