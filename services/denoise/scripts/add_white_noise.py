#!/usr/bin/env python3
"""Adds white Gaussian noise to the six sensor columns of a protocol IMU CSV (standard library only).

For the chapter-like SNR table (SPEC §7: the chapter had 4.2–5.5 dB before denoising):
the noise of each column has σ = rms(clean column over the first --over samples) · 10^(−snr_db/20),
so that every column starts at about --snr-db dB over the table's rows. Fixed seed.

    python3 services/denoise/scripts/add_white_noise.py runs/x/imu_ideal.csv runs/x/noisy.csv --snr-db 5
"""

import argparse
import math
import random

COLUMNS = 6  # gyro x y z, accel x y z: the cells after seq and time_s


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ideal")
    p.add_argument("raw")
    p.add_argument("--snr-db", type=float, default=5.0)
    p.add_argument("--over", type=int, default=5000, help="rows whose rms sets sigma (default 5000)")
    p.add_argument("--seed", type=int, default=2026)
    a = p.parse_args()
    with open(a.ideal) as f:
        header = f.readline().rstrip("\n")
        rows = [line.rstrip("\n").split(",") for line in f if line.strip()]
    head = rows[: a.over]
    sigmas = []
    for c in range(COLUMNS):
        rms = math.sqrt(sum(float(r[2 + c]) ** 2 for r in head) / len(head))
        sigmas.append(rms * 10 ** (-a.snr_db / 20))
    rng = random.Random(a.seed)
    with open(a.raw, "w") as f:
        f.write(header + "\n")
        for r in rows:
            cells = r[:2] + [repr(float(r[2 + c]) + rng.gauss(0.0, sigmas[c])) for c in range(COLUMNS)] + r[8:]
            f.write(",".join(cells) + "\n")
    names = header.split(",")[2:8]
    print("sigma per column: " + ", ".join(f"{n} {s:.4g}" for n, s in zip(names, sigmas)))


if __name__ == "__main__":
    main()
