#!/usr/bin/env python3
"""The pyins anchor: pyins's loosely coupled feedback filter (`run_feedback_filter`, 15 states:
INS errors, gyro and accelerometer biases) run on the IMU and fix files of a strapsim run, its
solution written as a strapsim nav CSV so that `strapsim compare` scores both the same way.

    python3 -m venv target/pyins-venv && target/pyins-venv/bin/pip install python-ins
    strapsim run aided --offline --out runs/aided
    target/pyins-venv/bin/python services/ekf/benches/pyins_anchor.py runs/aided
    strapsim compare runs/aided/pyins_nav.csv runs/aided/truth.csv

(pyins is published on PyPI as `python-ins`.) The filter gets what strapsim's does: the same
IMU file (imu_clean.csv: interval averages, turned into increments), the fixes at their valid
times with their reported 1σ (position, and NED velocity unless --position-only), the antenna
lever arm, the same initial state (the first row of nav_aided.csv, which holds the drawn
initial errors) and initial σ, and the sensor model of the same IMU config (ARW, VRW, bias
instability as a random constant of σ_B plus the walk 2σ_B²/τ; the accelerometer bias σ as
strapsim's mapping gives it, misalignment at 1 g). It prints the filter's wall time and IMU
steps per second.
"""

import argparse
import math
import sys
import time

import numpy as np
import pandas as pd
from pyins import filters, inertial_sensor, measurements, strapdown

DEG = math.pi / 180


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a strapsim run folder (imu_clean.csv, gnss.csv, nav_aided.csv)")
    p.add_argument("--imu", default="imu_clean.csv")
    p.add_argument("--out", default="pyins_nav.csv")
    p.add_argument("--position-only", action="store_true", help="no velocity measurements")
    p.add_argument("--lever-arm-m", default="1,0,-0.8")
    p.add_argument("--pos-sd", type=float, default=3.0, help="initial position σ, m (one for all axes)")
    p.add_argument("--vel-sd", type=float, default=0.3)
    p.add_argument("--level-sd", type=float, default=0.1, help="deg")
    p.add_argument("--azimuth-sd", type=float, default=1.0, help="deg")
    # ADIS16465 (strapsim preset): ARW 0.15 deg/sqrt(h), 2 deg/h instability, tau 100 s;
    # VRW 0.012 m/s/sqrt(h), 3.6 ug; misalignment 0.0167 deg per entry (x sqrt 2 at 1 g).
    p.add_argument("--arw-deg-sqrt-h", type=float, default=0.15)
    p.add_argument("--gyro-bias-deg-h", type=float, default=2.0)
    p.add_argument("--vrw-m-s-sqrt-h", type=float, default=0.012)
    p.add_argument("--accel-bias-m-s2", type=float, default=math.sqrt(2) * 0.0167 * DEG * 9.80665)
    p.add_argument("--accel-instability-ug", type=float, default=3.6)
    p.add_argument("--tau-s", type=float, default=100.0)
    p.add_argument("--time-step", type=float, default=0.1, help="pyins covariance step, s")
    p.add_argument("--reexpress-covariance", action="store_true",
                   help="pyins's filter with its covariance re-expressed after each closed-loop "
                        "correction (pyins_heading_step.py, case h)")
    p.add_argument("--bias-noise-scale", type=float, default=1.0,
                   help="multiplies the bias walk densities (strapsim's [ekf] bias_noise_scale)")
    a = p.parse_args(argv)
    run = a.run.rstrip("/")

    imu = pd.read_csv(f"{run}/{a.imu}")
    t = imu["time_s"].to_numpy()
    dt = np.diff(np.concatenate([[0.0], t]))
    inc = pd.DataFrame(index=np.concatenate([[0.0], t]))
    for i, ax in enumerate("xyz"):
        g = imu[f"gyro_{ax}_rad_s"].to_numpy() * dt
        f = imu[f"accel_{ax}_m_s2"].to_numpy() * dt
        # pyins takes increments with one "before" sample (for coning/sculling): the first again.
        inc[f"gyro_{ax}"] = np.concatenate([[g[0]], g])
        inc[f"accel_{ax}"] = np.concatenate([[f[0]], f])
    increments = strapdown.compute_increments_from_imu(inc, "increment")

    nav0 = pd.read_csv(f"{run}/nav_aided.csv").iloc[0]
    initial = pd.Series({
        "lat": nav0["lat_deg"], "lon": nav0["lon_deg"], "alt": nav0["alt_m"],
        "VN": nav0["vel_n_m_s"], "VE": nav0["vel_e_m_s"], "VD": nav0["vel_d_m_s"],
        "roll": nav0["roll_deg"], "pitch": nav0["pitch_deg"], "heading": nav0["yaw_deg"] % 360,
    }, name=0.0)

    gnss = pd.read_csv(f"{run}/gnss.csv")
    lever = np.array([float(x) for x in a.lever_arm_m.split(",")])
    fixes = gnss[(gnss["content"] & 1) != 0].set_index("valid_time_s")
    pos = measurements.Position(
        fixes.rename(columns={"lat_deg": "lat", "lon_deg": "lon", "alt_m": "alt"}), 1.0, lever)
    sig = fixes[["sigma_pos_n_m", "sigma_pos_e_m", "sigma_pos_d_m"]].iloc[0].to_numpy()
    pos.R = np.diag(sig ** 2)
    obs = [pos]
    if not a.position_only:
        vfix = gnss[(gnss["content"] & 2) != 0].set_index("valid_time_s")
        vel = measurements.NedVelocity(
            vfix.rename(columns={"vel_n_m_s": "VN", "vel_e_m_s": "VE", "vel_d_m_s": "VD"}), 1.0, lever)
        vsig = vfix[["sigma_vel_n_m_s", "sigma_vel_e_m_s", "sigma_vel_d_m_s"]].iloc[0].to_numpy()
        vel.R = np.diag(vsig ** 2)
        obs.append(vel)

    walk = lambda sigma: math.sqrt(a.bias_noise_scale * 2 * sigma ** 2 / a.tau_s)
    gyro_bias = a.gyro_bias_deg_h * DEG / 3600
    accel_instab = a.accel_instability_ug * 1e-6 * 9.80665
    gyro_model = inertial_sensor.EstimationModel(
        bias_sd=gyro_bias, noise=a.arw_deg_sqrt_h * DEG / 60, bias_walk=walk(gyro_bias))
    accel_model = inertial_sensor.EstimationModel(
        bias_sd=math.hypot(a.accel_bias_m_s2, accel_instab), noise=a.vrw_m_s_sqrt_h / 60,
        bias_walk=walk(accel_instab))

    start = time.perf_counter()
    run_filter = filters.run_feedback_filter
    if a.reexpress_covariance:
        from pyins_heading_step import reexpressing_filter
        run_filter = reexpressing_filter()
    result = run_filter(
        initial, a.pos_sd, a.vel_sd, a.level_sd, a.azimuth_sd, increments, gyro_model,
        accel_model, measurements=obs, time_step=a.time_step)
    wall = time.perf_counter() - start
    n = len(increments)
    print(f"pyins run_feedback_filter: {n} IMU steps, {len(fixes)} fixes in {wall:.2f} s "
          f"({n / wall:.0f} steps/s)")

    tr = result.trajectory
    heading = ((tr["heading"] + 180) % 360) - 180
    out = pd.DataFrame({
        "seq": np.arange(len(tr)),
        "time_s": tr.index.to_numpy(),
        "lat_deg": tr["lat"], "lon_deg": tr["lon"], "alt_m": tr["alt"],
        "vel_n_m_s": tr["VN"], "vel_e_m_s": tr["VE"], "vel_d_m_s": tr["VD"],
        "roll_deg": tr["roll"], "pitch_deg": tr["pitch"], "yaw_deg": heading,
    })
    with open(f"{run}/{a.out}", "w") as f:
        f.write(",".join(out.columns) + "\n")
        for row in out.itertuples(index=False):
            f.write(",".join([str(int(row[0]))] + [repr(float(v)) for v in row[1:]]) + "\n")
    print(f"wrote {run}/{a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
