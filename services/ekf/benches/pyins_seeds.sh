#!/usr/bin/env bash
# The pyins anchor over several seeds of the `aided` scenario, side by side with strapsim's
# filter: per seed the figures of the issue's comparison (horizontal, horizontal outside the
# outage, down, velocity N/E/D, roll, pitch, yaw, yaw from 40 s; RMSE), then their means and how
# many seeds strapsim's filter is at least as good on.
#
#   services/ekf/benches/pyins_seeds.sh [SEED...]      (default: 2026 1 2 3 4 5 6 7 8)
#
# Makes a venv with pyins (PyPI `python-ins`) under target/pyins-venv if there is none, writes
# the runs to target/pyins-seeds/s<SEED>/ and reuses a seed's pyins output if it is there
# (pyins takes about 4-5 min per seed on one core). Only strapsim's output is recomputed, so a
# change to the filter is scored against the same pyins runs.
set -euo pipefail
cd "$(dirname "$0")/../../.."
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(2026 1 2 3 4 5 6 7 8)
venv=target/pyins-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check python-ins pandas
fi
cargo build --release -q --bin strapsim
s=target/release/strapsim
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
for seed in "${seeds[@]}"; do
    d=target/pyins-seeds/s$seed
    "$s" run aided --offline --quiet --seed "$seed" --out "$d" --record truth,nav/aided,gnss,imu/clean >/dev/null
    if [ ! -f "$d/pyins_nav.csv" ]; then
        "$venv/bin/python" services/ekf/benches/pyins_anchor.py "$d" >"$d/pyins.log"
    fi
    for f in nav_aided pyins_nav; do
        "$s" compare "$d/$f.csv" "$d/truth.csv" --json >"$d/$f.all.json"
        "$s" compare "$d/$f.csv" "$d/truth.csv" --json --exclude 300,361 >"$d/$f.out.json"
        "$s" compare "$d/$f.csv" "$d/truth.csv" --json --from 40 >"$d/$f.40.json"
    done
done
"$venv/bin/python" - "${seeds[@]}" <<'PY'
import json, sys
cols = [("horizontal_m", "all", "horiz m"), ("horizontal_m", "out", "horiz, no outage"),
        ("down_m", "all", "down m"), ("vel_n_m_s", "all", "vN m/s"), ("vel_e_m_s", "all", "vE m/s"),
        ("vel_d_m_s", "all", "vD m/s"), ("roll_deg", "all", "roll deg"),
        ("pitch_deg", "all", "pitch deg"), ("yaw_deg", "all", "yaw deg"),
        ("yaw_deg", "40", "yaw from 40 s")]
def fig(seed, f, key, win):
    m = json.load(open(f"target/pyins-seeds/s{seed}/{f}.{win}.json"))["metrics"]
    return m[key]["rmse"]
seeds = sys.argv[1:]
print("RMSE per seed, strapsim ekf / pyins run_feedback_filter")
print(f"{'seed':>6} " + " ".join(f"{c[2]:>17}" for c in cols))
rows = {s: [(fig(s, "nav_aided", k, w), fig(s, "pyins_nav", k, w)) for k, w, _ in cols] for s in seeds}
for s in seeds:
    print(f"{s:>6} " + " ".join(f"{a:8.4f}/{b:8.4f}" for a, b in rows[s]))
n = len(seeds)
mean = [(sum(rows[s][i][0] for s in seeds) / n, sum(rows[s][i][1] for s in seeds) / n) for i in range(len(cols))]
print(f"{'mean':>6} " + " ".join(f"{a:8.4f}/{b:8.4f}" for a, b in mean))
print(f"{'wins':>6} " + " ".join(f"{sum(rows[s][i][0] <= rows[s][i][1] for s in seeds):>12}/{n:<4}" for i in range(len(cols))))
PY
