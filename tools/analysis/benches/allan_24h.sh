#!/usr/bin/env bash
# Whole-process comparison of `strapsim allan` with allantools on a 24 h, 100 Hz IMU CSV
# (8.64 M rows x 6 sensor columns, 1.3 GB): wall time and peak RSS of each (GNU time -v), side
# by side in ROUNDS rounds (default 3; each round runs strapsim on the CSV, strapsim on the raw
# dump and allantools, in that order), the medians and the ratios (of the medians, and the
# median of each round's ratio), the versions of the anchor's packages, and the largest
# relative difference of their octave ADEVs on that file.
#
#   tools/analysis/benches/allan_24h.sh [WORKDIR]      # ROUNDS=5 for more rounds
#
# The anchor runs on PYTHON if set, else on a venv the script makes once under
# target/allan-venv (pip install allantools numpy pandas). WORKDIR defaults to target/allan-bench.
#
# The record is generated once by the allan_24h bench (fixed seeds, see allan_24h.rs). Run it on
# an idle machine: both tools are timed as a user runs them, file already in the page cache.
set -euo pipefail
cd "$(dirname "$0")/../../.."
WORK=${1:-target/allan-bench}
ROUNDS=${ROUNDS:-3}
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
cargo build --release --quiet --bin strapsim
cargo bench --quiet -p strapsim-analysis --bench allan_24h -- "$CSV" --generate-only
cat "$CSV" "${CSV%.csv}.raw" > /dev/null # warm the page cache for all runs
"$PYTHON" - <<'PY'
import sys
from importlib.metadata import version
print(f"anchor: python {sys.version.split()[0]}, allantools {version('allantools')}, "
      f"pandas {version('pandas')}, numpy {version('numpy')}")
PY
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"

measure() { # name, round, command...
  local name=$1 round=$2; shift 2
  /usr/bin/time -v "$@" 2> "$WORK/$name.$round.time" > "$WORK/$name.out"
  local wall rss
  wall=$(grep 'Elapsed (wall clock)' "$WORK/$name.$round.time" | awk '{print $NF}')
  rss=$(grep 'Maximum resident set size' "$WORK/$name.$round.time" | awk '{print $NF}')
  printf '  round %d %-12s wall %8s  peak RSS %6d MB\n' "$round" "$name" "$wall" $((rss / 1024))
}

rm -f "$WORK"/*.time
for round in $(seq 1 "$ROUNDS"); do
    measure strapsim "$round" target/release/strapsim allan "$CSV" --json --plot "$WORK/allan.svg"
    cp "$WORK/strapsim.out" "$WORK/strapsim.json"
    measure strapsim-raw "$round" target/release/strapsim allan "${CSV%.csv}.raw" --json --plot "$WORK/allan-raw.svg"
    measure allantools "$round" "$PYTHON" tools/analysis/benches/allantools_24h.py "$CSV" "$WORK/allantools.json"
done
"$PYTHON" - "$WORK" "$ROUNDS" <<'PY'
import json, re, statistics, sys
work, rounds = sys.argv[1], int(sys.argv[2])
def read(name, r):
    t = open(f"{work}/{name}.{r}.time").read()
    wall = t.split("Elapsed (wall clock) time (h:mm:ss or m:ss):")[1].split()[0]
    secs = sum(float(p) * 60 ** i for i, p in enumerate(reversed(wall.split(":"))))
    cpu = sum(float(re.search(rf"{k} time \(seconds\): ([\d.]+)", t).group(1)) for k in ("User", "System"))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1)) / 1024
    return secs, cpu, rss
med, runs_of = {}, {}
for name in ("strapsim", "strapsim-raw", "allantools"):
    runs = runs_of[name] = [read(name, r) for r in range(1, rounds + 1)]
    walls = sorted(x[0] for x in runs)
    med[name] = tuple(statistics.median(x[i] for x in runs) for i in range(3))
    print(f"{name:<12} median of {rounds}: wall {med[name][0]:.2f} s ({walls[0]:.2f}-{walls[-1]:.2f}), "
          f"CPU {med[name][1]:.2f} s, peak RSS {med[name][2]:.0f} MB")
a = med["allantools"]
for name in ("strapsim", "strapsim-raw"):
    s = med[name]
    print(f"allan 24 h, {name} vs allantools + pandas: {a[0] / s[0]:.1f}x faster (wall, medians; goal >= 10x), "
          f"{a[1] / s[1]:.1f}x less CPU, {s[2] / a[2]:.2f} of the memory (goal <= 0.25)")
    # Each round's tools ran minutes apart at most: the ratio within a round is the one least
    # moved by the machine's slow and fast phases.
    per_round = [t[0] / x[0] for t, x in zip(runs_of["allantools"], runs_of[name])]
    print(f"  {name}, wall ratio round by round: {', '.join(f'{x:.1f}x' for x in per_round)}; "
          f"median {statistics.median(per_round):.1f}x")
s = json.load(open(f"{work}/strapsim.json")); ref = json.load(open(f"{work}/allantools.json"))
worst = 0.0
for c in s["columns"]:
    r = ref[c["name"]]
    assert r["taus"] == c["taus_s"] and r["n"] == c["n_allantools"], c["name"]
    worst = max(worst, max(abs(x - y) / y for x, y in zip(c["adev"], r["adev"])))
print(f"strapsim vs allantools on this file: max relative ADEV difference {worst:.2e}")
PY
