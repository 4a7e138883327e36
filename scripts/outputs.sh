#!/usr/bin/env bash
# Writes the outputs of every command on the built-in scenarios into a folder, one file per
# output (files the commands write, and their stdout), so that two builds can be compared byte
# for byte: scripts/check-outputs.sh does that against another commit.
#
#   scripts/outputs.sh BIN OUTDIR
#
# Only deterministic outputs are kept: wall times, pids and CPU figures of run summaries are
# removed from summary.json and from the run reports (whose run name, which holds this shell's
# pid, reads RUN there); the rest of them is compared, logs are not.
set -euo pipefail
bin=$(realpath "$1")
out=$2
rm -rf "$out"
mkdir -p "$out"
out=$(realpath "$out")
cd "$out"
s() { "$bin" "$@"; }

s scenarios >scenarios.txt
s presets >presets.txt
for p in chapter3 mpu6050 adis16465 adis16448-euroc stim300 hg1700 hg9900; do
    s presets "$p" >"preset-$p.toml"
done
s protocol --describe >protocol.txt
s protocol --describe --json >protocol.json

for sc in demo straight heading-altitude turn180 turn180-pitch-up; do
    s truth "$sc" --truth-out "truth-$sc.csv" --imu-out "ideal-$sc.csv" 2>/dev/null
done
s truth demo --rate 250 --duration 30 --truth-out truth-demo-250.csv --imu-out ideal-demo-250.csv 2>/dev/null

for p in chapter3 mpu6050 adis16465 adis16448-euroc stim300 hg1700 hg9900; do
    s imu ideal-demo.csv --preset "$p" --seed 7 --out "raw-$p.csv" 2>/dev/null
done
s imu ideal-turn180.csv --preset adis16465 --seed 1 --out raw-turn180.csv 2>/dev/null
raw=raw-adis16465.csv

d() { local name=$1; shift; s denoise "$raw" --reference ideal-demo.csv --out "clean-$name.csv" "$@" >"denoise-$name.txt" 2>/dev/null; }
d default
d soft --threshold soft
d hard --threshold hard
d perlevel --threshold soft --sigma per-level
d periodization --mode periodization
d db8-l5 --wavelet db8 --level 5
d max --level max
d lowpass --method lowpass --cutoff-hz 5
d lowpass-o4 --method lowpass --cutoff-hz 8 --order 4
d mavg --method moving-average --window 9
d none --method none
d stream --stream
d stream-b16 --stream --block 16
d stream-lowpass --stream --method lowpass --cutoff-hz 5
s denoise "$raw" --reference ideal-demo.csv --snr-table >denoise-snr-table.txt 2>/dev/null

for sc in demo straight heading-altitude turn180 turn180-pitch-up; do
    s ins "ideal-$sc.csv" --init-from "truth-$sc.csv" --out "nav-$sc.csv"
    s ins "ideal-$sc.csv" --init-from "truth-$sc.csv" --scheme first-order --out "nav-fo-$sc.csv"
    s compare "nav-$sc.csv" "truth-$sc.csv" >"compare-$sc.txt"
    s compare "nav-$sc.csv" "truth-$sc.csv" --json >"compare-$sc.json"
done
s ins raw-turn180.csv --init-from truth-turn180.csv --out nav-raw-turn180.csv
s ins clean-default.csv --init-from truth-demo.csv --out nav-clean-demo.csv
s ins ideal-demo.csv --init-from truth-demo.csv --sample-convention instantaneous --out nav-inst-demo.csv
s compare nav-clean-demo.csv truth-demo.csv --json >compare-clean-demo.json

s allan "$raw" >allan.txt
s allan "$raw" --json >allan.json
s allan "$raw" --units datasheet --plot allan.svg >allan-datasheet.txt 2>/dev/null
s allan raw-chapter3.csv --taus decade --json >allan-chapter3-decade.json

# The live chain and its offline twin; summary.json without its timing fields.
strip() {
    python3 - "$1" <<'EOF'
import json, sys
p = sys.argv[1]
d = json.load(open(p))
for k in ("run", "wall_s", "throughput_samples_per_s", "stages", "pacing"):
    d.pop(k, None)
if d.get("ins_errors"):
    d["ins_errors"].pop("nav", None)
    d["ins_errors"].pop("truth", None)
open(p, "w").write(json.dumps(d, indent=1, sort_keys=True) + "\n")
EOF
}
runs=$out/runs
for mode in live offline; do
    flag=""
    [ "$mode" = offline ] && flag=--offline
    s run demo --name "golden-$mode-$$" --out "$runs/demo-$mode" $flag >/dev/null 2>&1
    s run straight --rate 50 --duration 20 --name "golden-s-$mode-$$" --out "$runs/straight-$mode" \
        --format raw $flag >/dev/null 2>&1
done
# Raw recordings of a live run carry CLOCK_MONOTONIC stamps (header bytes 16..32 of every
# record): zeroed, the rest of every record is compared.
mask_stamps() {
    python3 - "$1" <<'EOF'
import struct, sys
p = sys.argv[1]
b = bytearray(open(p, "rb").read())
size = struct.unpack_from("<I", b, 12)[0]
for off in range(64, len(b), size):
    b[off + 16:off + 32] = bytes(16)
open(p, "wb").write(bytes(b))
EOF
}
# A report without its timing rows (Markdown and HTML table rows), its run name read as RUN.
strip_report() {
    python3 - "$@" <<'EOF'
import re, sys
name, paths = sys.argv[1], sys.argv[2:]
timing = re.compile(r"^(\| |<tr><th>)(wall time|throughput|CPU )")
for p in paths:
    lines = open(p, encoding="utf-8").read().replace(name, "RUN").splitlines(True)
    open(p, "w", encoding="utf-8").write("".join(l for l in lines if not timing.match(l)))
EOF
}
for r in "$runs"/*; do
    rm -rf "$r/logs" "$r/summary.txt" "$r/pacing.json"
    name=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["run"])' "$r/summary.json")
    strip "$r/summary.json"
    [ -e "$r/report.md" ] && strip_report "$name" "$r/report.md" "$r/report.html"
    for f in "$r"/*.raw; do
        [ -e "$f" ] && mask_stamps "$f"
    done
done
echo "outputs written to $out ($(find "$out" -type f | wc -l) files)"
