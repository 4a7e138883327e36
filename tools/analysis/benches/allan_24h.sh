#!/usr/bin/env bash
# Whole-process comparison of `strapsim allan` with allantools on a 24 h, 100 Hz IMU CSV
# (8.64 M rows x 6 sensor columns, 1.3 GB): wall time and peak RSS of each (GNU time -v), and the
# largest relative difference of their octave ADEVs on that file.
#
#   tools/analysis/benches/allan_24h.sh [WORKDIR]
#
# The anchor runs on PYTHON if set, else on a venv the script makes once under
# target/allan-venv (pip install allantools numpy pandas). WORKDIR defaults to target/allan-bench.
#
# The record is generated once by the allan_24h bench (fixed seeds, see allan_24h.rs). Run it on
# an idle machine: both tools are timed as a user runs them, file already in the page cache.
set -euo pipefail
cd "$(dirname "$0")/../../.."
WORK=${1:-target/allan-bench}
if [ -z "${PYTHON:-}" ]; then
    venv=target/allan-venv
    if ! "$venv/bin/python" -c 'import allantools, numpy, pandas' 2>/dev/null; then
        python3 -m venv "$venv"
        "$venv/bin/pip" install -q --disable-pip-version-check allantools numpy pandas
    fi
    PYTHON="$PWD/$venv/bin/python"
fi
mkdir -p "$WORK"
WORK=$(cd "$WORK" && pwd) # absolute: cargo runs the bench in its package folder
CSV="$WORK/imu-24h.csv"
cargo build --release --quiet
cargo bench --quiet -p strapsim-analysis --bench allan_24h -- "$CSV" --generate-only
cat "$CSV" "${CSV%.csv}.raw" > /dev/null # warm the page cache for all runs

measure() { # name, command...
  local name=$1; shift
  /usr/bin/time -v "$@" 2> "$WORK/$name.time" > "$WORK/$name.out"
  local wall rss
  wall=$(grep 'Elapsed (wall clock)' "$WORK/$name.time" | awk '{print $NF}')
  rss=$(grep 'Maximum resident set size' "$WORK/$name.time" | awk '{print $NF}')
  printf '%-12s wall %8s  peak RSS %6d MB   %s\n' "$name" "$wall" $((rss / 1024)) "$*"
}

measure strapsim target/release/strapsim allan "$CSV" --json --plot "$WORK/allan.svg"
measure strapsim-raw target/release/strapsim allan "${CSV%.csv}.raw" --json --plot "$WORK/allan-raw.svg"
measure allantools "$PYTHON" tools/analysis/benches/allantools_24h.py "$CSV" "$WORK/allantools.json"
cp "$WORK/strapsim.out" "$WORK/strapsim.json"
"$PYTHON" - "$WORK/strapsim.json" "$WORK/allantools.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); a = json.load(open(sys.argv[2]))
worst = 0.0
for c in s["columns"]:
    ref = a[c["name"]]
    assert ref["taus"] == c["taus_s"] and ref["n"] == c["n_allantools"], c["name"]
    worst = max(worst, max(abs(x - y) / y for x, y in zip(c["adev"], ref["adev"])))
print(f"strapsim vs allantools on this file: max relative ADEV difference {worst:.2e}")
PY
