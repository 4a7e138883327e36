#!/usr/bin/env python3
"""PyWavelets anchor for `denoise_throughput.rs`: the same data, db4 level 3 symmetric, one core.

`cargo bench -p strapsim-denoise` runs it in the same run as strapsim (see README.md here); alone:

    python3 services/denoise/benches/pywt_bench.py [--input X.f64] [--reps 10] [--out PREFIX] [--json]

Approximation-only is the usual pywt recipe: wavedec, details replaced by zeros, waverec, trim.
Soft: the universal threshold from median(|cD1|)/0.6745 applied with pywt.threshold. Each figure
is the best of `--reps` wall-clock runs. The checksums equal the Rust benchmark's when both compute
the same numbers. `--input` reads the signal (raw little-endian float64, as the Rust benchmark
writes it) instead of generating it; `--out` writes each recipe's output to PREFIX-<recipe>.f64;
`--json` ends with one JSON line of the results.
"""

import argparse
import json
import time
from importlib.metadata import version

import numpy as np
import pywt

N = 1 << 20
MASK = (1 << 64) - 1


def data(n):
    out = np.empty(n)
    s = 2026
    for k in range(n):
        s = (s + 0x9E3779B97F4A7C15) & MASK
        z = s
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z ^= z >> 31
        out[k] = np.sin(k * 0.001) + ((z >> 11) / float(1 << 53) - 0.5)
    return out


def approx(x):
    c = pywt.wavedec(x, "db4", mode="symmetric", level=3)
    c = [c[0]] + [np.zeros_like(d) for d in c[1:]]
    return pywt.waverec(c, "db4", mode="symmetric")[: len(x)]


def soft(x):
    c = pywt.wavedec(x, "db4", mode="symmetric", level=3)
    lam = np.median(np.abs(c[-1])) / 0.6745 * np.sqrt(2 * np.log(len(x)))
    c = [c[0]] + [pywt.threshold(d, lam, mode="soft") for d in c[1:]]
    return pywt.waverec(c, "db4", mode="symmetric")[: len(x)]


def best(f, x, reps):
    t_best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        y = f(x)
        t_best = min(t_best, time.perf_counter() - t)
    return t_best, y


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--input", help="the signal as raw little-endian float64 (default: generate it)")
    p.add_argument("--reps", type=int, default=10, help="runs per figure, the best is kept (10)")
    p.add_argument("--out", help="write each recipe's output to OUT-<recipe>.f64")
    p.add_argument("--json", action="store_true", help="end with one JSON line of the results")
    a = p.parse_args()
    x = np.fromfile(a.input, dtype="<f8") if a.input else data(N)
    n = len(x)
    # The installed distribution's version (PyWavelets 1.9.0's wheel reports 1.8.0 as pywt.__version__).
    pywt_version = version("PyWavelets")
    print(f"PyWavelets {pywt_version}, numpy {np.__version__}: {n} samples, db4 level 3 symmetric, best of {a.reps}")
    results = {"pywavelets": pywt_version, "numpy": np.__version__, "samples": n}
    for key, name, f in [
        ("approx", "pywt approx (wavedec, zeros, waverec)", approx),
        ("soft", "pywt soft universal threshold", soft),
    ]:
        t, y = best(f, x, a.reps)
        s = float(np.sum(y))
        print(f"{name:<44} {n / t / 1e6:>10.1f} Msamples/s  ({t * 1e3:.2f} ms per {n} samples, checksum {s:.9e})")
        results[key] = {"seconds": t, "checksum": s}
        if a.out:
            y.astype("<f8").tofile(f"{a.out}-{key}.f64")
    if a.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
