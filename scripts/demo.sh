#!/usr/bin/env bash
# The main job: install refdem and compute the effective conductivity of the bundled packing.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -e .
refdem conductivity "$@"
