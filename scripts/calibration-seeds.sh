#!/usr/bin/env bash
# The raw and the calibrated sensor of a scenario over several seeds, offline: per seed,
# `strapsim calibrate` with the run's seed (the unit that flies is the one calibrated), then the
# scenario with and without `[imu] calibration`, each `strapsim compare`d against its truth.
#
#   scripts/calibration-seeds.sh [SCENARIO [PRESET [SEEDS [CALIBRATE ARGS...]]]]
#   scripts/calibration-seeds.sh demo adis16465 "1 2 3 4 5 6 7 8" --min-significance 0
#
# SCENARIO is a file of scenarios/ by name (default demo) whose [imu] table has
# `preset = "PRESET"` (default adis16465). Prints one line per seed and the means over the
# seeds; works in target/calibration-seeds/. STRAPSIM names the binary (default
# target/release/strapsim, built first).
set -euo pipefail
cd "$(dirname "$0")/.."
scenario=${1:-demo}
preset=${2:-adis16465}
seeds=${3:-1 2 3 4 5 6 7 8}
shift $(($# < 3 ? $# : 3))
if [ -z "${STRAPSIM:-}" ]; then
    cargo build --release -q --bin strapsim
    STRAPSIM=target/release/strapsim
fi
bin=$(realpath "$STRAPSIM")
src=$(realpath "scenarios/$scenario.toml")
grep -q "^preset = \"$preset\"$" "$src" || { echo "no preset = \"$preset\" line in $src" >&2; exit 2; }
work=target/calibration-seeds
rm -rf "$work" && mkdir -p "$work" && cd "$work"
sed "s|^preset = \"$preset\"$|&\ncalibration = \"cal.toml\"|" "$src" > cal.scenario.toml
metric() { jq -r ".metrics.$2.rmse" "$1"; }
printf '%-6s %12s %12s %12s %12s %12s %12s\n' seed raw_hor_m cal_hor_m raw_down_m cal_down_m raw_att_deg cal_att_deg
for s in $seeds; do
    "$bin" calibrate --preset "$preset" --seed "$s" "$@" --out cal.toml > "cal-$s.txt" 2> "cal-$s.err"
    cp cal.toml "cal-$s.toml"
    for k in raw cal; do
        scn=$scenario
        [ "$k" = cal ] && scn=cal.scenario.toml
        "$bin" run "$scn" --offline --seed "$s" --record nav,truth --out "$k-$s" -q > /dev/null 2>&1
        "$bin" compare "$k-$s/nav.csv" "$k-$s/truth.csv" --json > "$k-$s.json"
        rm -rf "$k-$s"
    done
    printf '%-6s %12.2f %12.2f %12.2f %12.2f %12.4f %12.4f\n' "$s" \
        "$(metric raw-$s.json horizontal_m)" "$(metric cal-$s.json horizontal_m)" \
        "$(metric raw-$s.json down_m)" "$(metric cal-$s.json down_m)" \
        "$(metric raw-$s.json attitude_deg)" "$(metric cal-$s.json attitude_deg)"
done | tee seeds.txt
awk 'NR > 0 { for (i = 2; i <= 7; i++) m[i] += $i; n++ }
     END { printf "%-6s %12.2f %12.2f %12.2f %12.2f %12.4f %12.4f\n", "mean", m[2]/n, m[3]/n, m[4]/n, m[5]/n, m[6]/n, m[7]/n }' seeds.txt
awk '{ b += ($3 < $2) } END { printf "calibrated horizontal RMSE smaller in %d of %d seeds\n", b, NR }' seeds.txt
awk '{ d = $3 - $2; s += d; s2 += d * d; a = $7 - $6; t += a; t2 += a * a }
     END { n = NR; printf "calibrated - raw, mean over seeds (+- its standard error): horizontal %.1f +- %.1f m, attitude %.4f +- %.4f deg\n",
           s/n, sqrt((s2/n - (s/n)^2) / (n - 1)), t/n, sqrt((t2/n - (t/n)^2) / (n - 1)) }' seeds.txt
