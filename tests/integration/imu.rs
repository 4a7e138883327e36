//! `strapsim imu` and `strapsim presets`: real runs of the binary on small generated CSV files.

use std::path::{Path, PathBuf};

use strapsim_protocol::csv::IMU_HEADER;

use crate::common::{TempDir, fails_with, p, run as strapsim, succeeds, text};

/// A fresh directory for one test, removed at its end.
fn scratch(name: &str) -> TempDir {
    TempDir::new(&format!("imu-{name}"))
}

/// An ideal IMU file at 100 Hz: slow rotation, gravity, and `spin` rad/s about z from sample
/// 100 on (for saturation).
fn write_ideal(dir: &Path, n: usize, spin: f64) -> PathBuf {
    let path = dir.join("ideal.csv");
    let mut text = format!("{IMU_HEADER}\n");
    for k in 0..n {
        let t = (k + 1) as f64 / 100.0;
        let wz = if k >= 100 { spin } else { 0.01 };
        let v = [0.02 * (0.3 * t).sin(), -0.01, wz, 0.3 * (0.1 * t).cos(), 0.05, -9.80665];
        let cells: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        text += &format!("{k},{t:?},{},25\n", cells.join(","));
    }
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn imu_applies_a_preset_and_keeps_the_rows() {
    let dir = scratch("preset");
    let ideal = write_ideal(&dir, 500, 0.01);
    let out = dir.join("raw.csv");
    let err =
        succeeds(&strapsim(&["imu", p(&ideal), "--preset", "adis16465", "--seed", "3", "--out", p(&out)]));
    assert!(err.contains("strapsim imu: 500 samples at 100 Hz"), "{err}");
    assert!(err.contains("preset adis16465, seed 3"), "{err}");
    assert!(err.contains("0 of 500 samples saturated"), "{err}");
    let raw = std::fs::read_to_string(&out).unwrap();
    let ideal_text = std::fs::read_to_string(&ideal).unwrap();
    assert_eq!(raw.lines().count(), 501);
    assert_eq!(raw.lines().next(), Some(IMU_HEADER));
    for (a, b) in raw.lines().zip(ideal_text.lines()).skip(1) {
        let (ca, cb): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
        assert_eq!(ca[..2], cb[..2], "seq and time_s are kept");
        assert_ne!(ca[2..8], cb[2..8], "the sensors got errors");
    }
}

#[test]
fn same_seed_gives_a_bit_identical_file_and_another_seed_does_not() {
    let dir = scratch("seeds");
    let ideal = write_ideal(&dir, 2000, 0.01);
    let cfg = dir.join("imu.toml");
    // Every stochastic term, and quantization, on both triads.
    std::fs::write(
        &cfg,
        "preset = \"stim300\"\n[temperature]\nkind = \"ramp\"\nstart_c = 20\nend_c = 30\nduration_s = 20\n\
         [gyro]\nrrw_deg_h_sqrt_h = 0.3\nbias_run_to_run_deg_h = 5\nquantization_lsb_urad = 0.5\n\
         [accel]\nrrw_m_s_h_sqrt_h = 0.1\nquantization_lsb_mm_s = 0.01\n",
    )
    .unwrap();
    let run = |seed: &str, name: &str| {
        let out = dir.join(name);
        succeeds(&strapsim(&["imu", p(&ideal), "--config", p(&cfg), "--seed", seed, "--out", p(&out)]));
        std::fs::read(out).unwrap()
    };
    let (a, b, c) = (run("7", "a.csv"), run("7", "b.csv"), run("8", "c.csv"));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn saturation_is_counted_in_the_summary() {
    let dir = scratch("saturation");
    // 6 rad/s (344 °/s) about z from sample 100 on: the ADIS16465-1 (±125 °/s) clips it in 400
    // of 500 samples, the STIM300 (±400 °/s) does not.
    let ideal = write_ideal(&dir, 500, 6.0);
    let out = dir.join("raw.csv");
    let err = succeeds(&strapsim(&["imu", p(&ideal), "--preset", "adis16465", "--out", p(&out)]));
    assert!(err.contains("400 of 500 samples saturated (gyro x/y/z 0/0/400, accel x/y/z 0/0/0)"), "{err}");
    let err = succeeds(&strapsim(&["imu", p(&ideal), "--preset", "stim300", "--out", p(&out)]));
    assert!(err.contains("0 of 500 samples saturated"), "{err}");
}

#[test]
fn bad_configs_fail_naming_file_line_column_and_key() {
    let dir = scratch("bad");
    let ideal = write_ideal(&dir, 10, 0.01);
    let out = dir.join("raw.csv");
    let cases = [
        (
            "[gyro]\narw_deg_sqrt_h = 0.1\nangle_random_walk = 0.2\n",
            "imu.toml:3:1: gyro.angle_random_walk: unknown field `angle_random_walk`",
        ),
        (
            "[accel]\nvrw_m_s_sqrt_h = -0.1\n",
            "imu.toml:2:18: accel.vrw_m_s_sqrt_h: expected finite numbers ≥ 0",
        ),
        (
            "[gyro]\nbias_instability_deg_h = 1\nbias_instability_tau_s = 0\n",
            "imu.toml:3:26: gyro.bias_instability_tau_s: expected finite numbers > 0",
        ),
        (
            "[gyro]\nbias_instability_deg_h = 1\n",
            "imu.toml:2:26: gyro.bias_instability_deg_h: a Gauss–Markov bias instability needs its correlation time",
        ),
        (
            "[gyro]\nbias_deg_h = nan\n",
            "imu.toml:2:14: gyro.bias_deg_h: expected finite numbers, found [NaN, NaN, NaN]",
        ),
        (
            "[temperature]\nkind = \"table\"\npoints = [[0, 20], [10, 25], [5, 30]]\n",
            "imu.toml:3:30: temperature.points[3]: time must increase strictly from point to point: 5 s follows 10 s",
        ),
        (
            "[gyro]\narw_deg_sqrt_h = 0.1\nnoise_density_deg_s_sqrt_hz = 0.002\n",
            "`arw_deg_sqrt_h` and `noise_density_deg_s_sqrt_hz` are two spellings",
        ),
        (
            "[gyro]\nbias_deg_h = 1e300\n",
            "imu.toml:2:14: gyro.bias_deg_h: expected numbers in [-3.6e6, 3.6e6], found [1e300, 1e300, 1e300]",
        ),
        (
            "[[accel.vibration]]\nfrequency_hz = 1e300\namplitude_g = 1\n",
            "imu.toml:2:16: accel.vibration[1].frequency_hz: expected a number in (0, 1e6], found 1e300",
        ),
        (
            "preset = \"mpu9250\"\n",
            "imu.toml:1:10: preset: unknown preset `mpu9250` (presets: chapter3, mpu6050",
        ),
    ];
    for (toml, message) in cases {
        let cfg = dir.join("imu.toml");
        std::fs::write(&cfg, toml).unwrap();
        let o = strapsim(&["imu", p(&ideal), "--config", p(&cfg), "--out", p(&out)]);
        let message = message.replace("imu.toml", p(&cfg));
        fails_with(&o, &message);
    }
}

#[test]
fn preset_and_config_are_exclusive_and_one_is_required() {
    let dir = scratch("args");
    let ideal = write_ideal(&dir, 10, 0.01);
    let out = dir.join("raw.csv");
    fails_with(&strapsim(&["imu", p(&ideal), "--preset", "nope", "--out", p(&out)]), "unknown preset `nope`");
    let o = strapsim(&["imu", p(&ideal), "--preset", "chapter3", "--config", "x.toml", "--out", p(&out)]);
    fails_with(&o, "cannot be used with");
    fails_with(&strapsim(&["imu", p(&ideal), "--out", p(&out)]), "--config");
}

#[test]
fn an_input_off_its_sample_period_is_rejected_with_its_line() {
    let dir = scratch("period");
    let ideal = dir.join("ideal.csv");
    let row = |k: usize, t: f64| format!("{k},{t:?},0,0,0,0,0,-9.8,25\n");
    std::fs::write(&ideal, format!("{IMU_HEADER}\n{}{}{}", row(0, 0.01), row(1, 0.02), row(2, 0.04)))
        .unwrap();
    let o = strapsim(&["imu", p(&ideal), "--preset", "chapter3", "--out", p(&dir.join("raw.csv"))]);
    fails_with(&o, &format!("{}:4: imu: sample at t = 0.04 s follows t = 0.02 s", p(&ideal)));
}

#[test]
fn presets_lists_every_preset_and_prints_one_as_a_file() {
    let o = strapsim(&["presets"]);
    let list = text(&o.stdout);
    assert!(o.status.success());
    for name in ["chapter3", "mpu6050", "adis16465", "adis16448-euroc", "stim300", "hg1700", "hg9900"] {
        assert!(list.lines().any(|l| l.starts_with(name)), "{name} missing:\n{list}");
    }
    assert!(list.contains("deg/rt-h"), "{list}");
    let o = strapsim(&["presets", "mpu6050"]);
    let file = text(&o.stdout);
    assert!(file.contains("noise_density_deg_s_sqrt_hz = 0.005"), "{file}");
    // The printed file is a valid config that gives the preset itself.
    let dir = scratch("presets");
    let ideal = write_ideal(&dir, 50, 0.01);
    let cfg = dir.join("mpu6050.toml");
    std::fs::write(&cfg, file).unwrap();
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    succeeds(&strapsim(&["imu", p(&ideal), "--config", p(&cfg), "--out", p(&a)]));
    succeeds(&strapsim(&["imu", p(&ideal), "--preset", "mpu6050", "--out", p(&b)]));
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    fails_with(&strapsim(&["presets", "nope"]), "unknown preset `nope`");
}
