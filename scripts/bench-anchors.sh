#!/usr/bin/env bash
# Every performance goal next to its anchor, measured in one run on this machine, so that the
# ratios (not the absolute times) can be compared between machines:
#
#   scripts/bench-anchors.sh [--quick]
#
# - DWT: strapsim's offline and block-stream transforms vs PyWavelets on the same signal
#   (cargo bench -p strapsim-denoise --bench denoise_throughput, which runs the anchor itself).
# - Allan: `strapsim allan` vs allantools + pandas on a 24 h, 100 Hz IMU CSV, whole processes,
#   wall time and peak RSS, medians of 3 rounds run side by side (tools/analysis/benches/allan_24h.sh).
# - Chain: the live chain as fast as possible vs the bare iceoryx2 hop (strapsim bench chain).
# - Recording: the demo chain writing CSV (every topic, and the five without the IMU error
#   terms) vs the bare hop, medians of 3 rounds (strapsim bench record).
# - Latency: every hop of the demo chain at 1 kHz vs the bare hop (strapsim latency), under the
#   normal scheduler and, where this user may use SCHED_FIFO, at the best placement measured
#   (--rt-priority 10 --pin all=0).
# - INS steps/s and truth samples/s (no anchor: their goals are absolute rates; read them next
#   to the anchors' times of the same run).
#
# The anchors run from a venv made once under target/bench-venv (PyWavelets, numpy, allantools,
# pandas from PyPI); their versions and iceoryx2's are printed. --quick skips the 24 h Allan
# comparison (it writes a 1.3 GB file and takes a few minutes). Run it on an idle machine.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=false
[ "${1:-}" = "--quick" ] && quick=true

venv=target/bench-venv
if ! "$venv/bin/python" -c 'import pywt, numpy, allantools, pandas' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check PyWavelets numpy allantools pandas
fi
export PYTHON="$PWD/$venv/bin/python"
echo "== anchors"
"$PYTHON" - <<'PY'
import sys
from importlib.metadata import version
print(f"python {sys.version.split()[0]}, PyWavelets {version('PyWavelets')}, numpy {version('numpy')}, "
      f"allantools {version('allantools')}, pandas {version('pandas')}")
PY
echo "iceoryx2 $(grep -A1 '^name = "iceoryx2"$' Cargo.lock | sed -n 's/version = "\(.*\)"/\1/p')"
echo "machine: $(nproc) cores, $(uname -r), load $(cut -d' ' -f1-3 /proc/loadavg)"

cargo build --release --quiet --bin strapsim
bin=target/release/strapsim

echo "== DWT vs PyWavelets"
cargo bench --quiet -p strapsim-denoise --bench denoise_throughput

echo "== chain vs bare iceoryx2 hop"
"$bin" bench chain --samples 1000000 --dir target/bench-runs

echo "== demo chain recording CSV vs bare iceoryx2 hop (3 rounds, medians)"
"$bin" bench record --samples 600000 --rounds 3 --dir target/bench-runs

echo "== latency vs bare hop (demo at 1 kHz, 20 s)"
"$bin" latency demo --rate 1000 --duration 20 --out target/bench-runs/latency
echo "== the same under SCHED_FIFO on one core (--rt-priority 10 --pin all=0)"
"$bin" latency demo --rate 1000 --duration 20 --rt-priority 10 --pin all=0 --out target/bench-runs/latency-rt \
    || echo "(not measured: this user may not use SCHED_FIFO here)"

echo "== INS and truth"
cargo bench --quiet -p strapsim-ins --bench ins_steps
cargo bench --quiet -p strapsim-truth --bench truth_samples

if ! $quick; then
    echo "== Allan 24 h vs allantools (3 rounds, medians)"
    tools/analysis/benches/allan_24h.sh target/allan-bench
fi
