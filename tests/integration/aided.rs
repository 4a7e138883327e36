//! Aided navigation: the `aided` chain live and offline, the offline gnss and ekf commands, and
//! the filter's consistency over a 20-seed Monte Carlo (NEES against the χ² bounds, bias
//! estimates against `imu/errors` within their 3σ).

use std::collections::HashMap;
use std::path::Path;

use crate::common::{TempDir, run_err, run_ok};

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines.map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect();
    (head, rows)
}

/// Rows of a CSV by time (ns), as column name → value.
struct Table {
    col: HashMap<String, usize>,
    rows: Vec<Vec<f64>>,
    at: HashMap<i64, usize>,
}

impl Table {
    fn read(path: &Path) -> Table {
        let (head, rows) = csv(path);
        let col = head.iter().enumerate().map(|(i, h)| (h.clone(), i)).collect();
        let at = rows.iter().enumerate().map(|(i, r)| ((r[1] * 1e9).round() as i64, i)).collect();
        Table { col, rows, at }
    }
    fn get(&self, t_ns: i64, c: &str) -> f64 {
        self.rows[self.at[&t_ns]][self.col[c]]
    }
    fn v3(&self, t_ns: i64, cols: [&str; 3]) -> [f64; 3] {
        cols.map(|c| self.get(t_ns, c))
    }
}

#[test]
fn the_aided_chain_runs_live_as_separate_processes_byte_identical_to_offline() {
    let dir = TempDir::new("aided-twin");
    let (live, offline) = (dir.arg("live"), dir.arg("offline"));
    let name = format!("t-aided-{}", std::process::id());
    run_ok(&["run", "aided", "--name", &name, "--out", &live]);
    run_ok(&["run", "aided", "--offline", "--out", &offline]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(Path::new(&live).join("summary.json")).unwrap())
            .unwrap();
    let mut names: Vec<&str> =
        summary["stages"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["denoise", "ekf", "gnss", "imu", "ins", "record", "truth"]);
    for f in [
        "truth.csv",
        "imu_ideal.csv",
        "imu_raw.csv",
        "imu_errors.csv",
        "imu_clean.csv",
        "nav.csv",
        "gnss.csv",
        "nav_aided.csv",
        "ekf_state.csv",
    ] {
        let a = std::fs::read(Path::new(&live).join(f)).unwrap();
        let b = std::fs::read(Path::new(&offline).join(f)).unwrap();
        assert!(a.len() > 1000, "{f} is nearly empty");
        assert!(a == b, "{f} differs between the live and the offline run");
    }
    // 600 s at 100 Hz, 1 Hz fixes (60 of them in the outage), the summary side by side.
    assert_eq!(csv(&Path::new(&live).join("gnss.csv")).1.len(), 600);
    assert_eq!(csv(&Path::new(&live).join("ekf_state.csv")).1.len(), 600);
    let aided = &summary["aided_errors"]["metrics"];
    let free = &summary["ins_errors"]["metrics"];
    let h = |m: &serde_json::Value| m["horizontal_m"]["rmse"].as_f64().unwrap();
    assert!(h(aided) < 5.0 && h(free) > 100.0, "aided {} m, free {} m", h(aided), h(free));
    let text = std::fs::read_to_string(Path::new(&live).join("summary.txt")).unwrap();
    assert!(text.contains("free_rmse   aided_rmse"), "{text}");
}

#[test]
fn the_offline_gnss_and_ekf_commands_work_on_files_and_name_bad_input() {
    let dir = TempDir::new("aided-offline");
    let (truth, ideal) = (dir.arg("truth.csv"), dir.arg("ideal.csv"));
    run_ok(&["truth", "aided", "--duration", "120", "--truth-out", &truth, "--imu-out", &ideal]);
    let (raw, gnss, nav, state) =
        (dir.arg("raw.csv"), dir.arg("gnss.csv"), dir.arg("nav.csv"), dir.arg("state.csv"));
    run_ok(&["imu", &ideal, "--preset", "adis16465", "--seed", "3", "--out", &raw]);
    run_ok(&["gnss", &truth, "--preset", "single-point", "--seed", "3", "--out", &gnss]);
    let (_, fixes) = csv(Path::new(&gnss));
    assert_eq!(fixes.len(), 121);
    run_ok(&["ekf", &raw, "--gnss", &gnss, "--init-from", &truth, "--out", &nav, "--state-out", &state]);
    let out = run_ok(&["compare", &nav, &truth, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["rows_matched"], 12_001);
    assert!(v["metrics"]["horizontal_m"]["rmse"].as_f64().unwrap() < 5.0, "{out}");
    let fixes = run_ok(&["compare", &gnss, &truth, "--json"]);
    let f: serde_json::Value = serde_json::from_str(&fixes).unwrap();
    assert_eq!(f["rows_matched"], 121);
    // Bad input names the file and line, or the key.
    let bad = dir.write("bad.toml", "preset = \"single-point\"\nsigma_h_m = -2\n");
    let e = run_err(&["gnss", &truth, "--config", &bad, "--out", &dir.arg("x.csv")]);
    assert!(e.contains("bad.toml:2:13: sigma_h_m: expected a finite number ≥ 0"), "{e}");
    let mut text = std::fs::read_to_string(&gnss).unwrap();
    text = text.replacen("\n3,3.0,", "\n3,x,", 1);
    let broken = dir.write("broken.csv", &text);
    let e = run_err(&["ekf", &raw, "--gnss", &broken, "--init-from", &truth, "--out", &dir.arg("y.csv")]);
    assert!(e.contains("broken.csv:5: time_s: expected a number, found `x`"), "{e}");
}

/// χ²_k quantile p by Wilson–Hilferty (0.1 % for k ≥ 30).
fn chi2(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

fn inv3(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let d = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let c = |i: usize, j: usize| {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        let (p, q) = ((j + 1) % 3, (j + 2) % 3);
        m[a][p] * m[b][q] - m[a][q] * m[b][p]
    };
    core::array::from_fn(|i| core::array::from_fn(|j| c(j, i) / d))
}

fn nees(x: [f64; 3], sigma: [f64; 3], corr: [f64; 3]) -> f64 {
    let [rxy, rxz, ryz] = corr;
    let r = [[1.0, rxy, rxz], [rxy, 1.0, ryz], [rxz, ryz, 1.0]];
    let p: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| sigma[i] * sigma[j] * r[i][j]));
    let pi = inv3(p);
    (0..3).map(|i| (0..3).map(|j| x[i] * pi[i][j] * x[j]).sum::<f64>()).sum()
}

/// Attitude error ψ of `Ĉ = (I + [ψ×]) C` from ZYX Euler angles in degrees.
fn psi(est: [f64; 3], tru: [f64; 3]) -> [f64; 3] {
    use strapsim_nav::{Attitude, Euler};
    let a = Attitude::from_euler(Euler::from_degrees(est[0], est[1], est[2]));
    let b = Attitude::from_euler(Euler::from_degrees(tru[0], tru[1], tru[2]));
    let v = (a * b.inverse()).quaternion().scaled_axis();
    [v.x, v.y, v.z]
}

#[test]
fn over_20_seeds_the_filter_is_consistent_with_its_covariance_and_the_true_sensor_errors() {
    const M: usize = 20;
    let dir = TempDir::new("aided-mc");
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/aided.toml")).unwrap();
    // Per update time: the sum over seeds of each block's NEES.
    let mut sums: HashMap<i64, [f64; 3]> = HashMap::new();
    let (mut bias_in, mut bias_n) = ([0u64; 6], 0u64);
    for seed in 1..=M {
        let text = base.replace("seed = 2026", &format!("seed = {seed}"));
        assert_ne!(text, base);
        let scenario = dir.write(&format!("s{seed}.toml"), &text);
        let out = dir.arg(&format!("run{seed}"));
        run_ok(&[
            "run",
            &scenario,
            "--offline",
            "--out",
            &out,
            "--record",
            "truth,imu/errors,nav/aided,ekf/state",
        ]);
        let d = Path::new(&out);
        let (truth, nav, state, errors) = (
            Table::read(&d.join("truth.csv")),
            Table::read(&d.join("nav_aided.csv")),
            Table::read(&d.join("ekf_state.csv")),
            Table::read(&d.join("imu_errors.csv")),
        );
        for (&t, _) in state.at.iter() {
            if t < 10_000_000_000 {
                continue;
            }
            let lat = truth.get(t, "lat_deg").to_radians();
            let h = truth.get(t, "alt_m");
            let r = strapsim_nav::earth::radii(lat);
            let dpos = [
                (nav.get(t, "lat_deg") - truth.get(t, "lat_deg")).to_radians() * (r.meridian_m + h),
                (nav.get(t, "lon_deg") - truth.get(t, "lon_deg")).to_radians()
                    * (r.prime_vertical_m + h)
                    * lat.cos(),
                -(nav.get(t, "alt_m") - h),
            ];
            let vel = ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"];
            let (ve, vt) = (nav.v3(t, vel), truth.v3(t, vel));
            let dvel = [ve[0] - vt[0], ve[1] - vt[1], ve[2] - vt[2]];
            let eul = ["roll_deg", "pitch_deg", "yaw_deg"];
            let datt = psi(nav.v3(t, eul), truth.v3(t, eul));
            let sig = |p: &str, u: &str, axes: [&str; 3]| axes.map(|a| state.get(t, &format!("{p}_{a}_{u}")));
            let ned = ["n", "e", "d"];
            let corr = |b: &str| ["ne", "nd", "ed"].map(|c| state.get(t, &format!("corr_{b}_{c}")));
            let e = sums.entry(t).or_insert([0.0; 3]);
            e[0] += nees(dpos, sig("sigma_pos", "m", ned), corr("pos"));
            e[1] += nees(dvel, sig("sigma_vel", "m_s", ned), corr("vel"));
            e[2] += nees(datt, sig("sigma_att", "rad", ned), corr("att"));
            if t >= 120_000_000_000 {
                bias_n += 1;
                let xyz = ["x", "y", "z"];
                for (k, (est, tru, s, u)) in [
                    ("gyro_bias", "gyro_error", "sigma_gyro_bias", "rad_s"),
                    ("accel_bias", "accel_error", "sigma_accel_bias", "m_s2"),
                ]
                .iter()
                .enumerate()
                {
                    for (i, a) in xyz.iter().enumerate() {
                        let err = state.get(t, &format!("{est}_{a}_{u}"))
                            - errors.get(t, &format!("{tru}_{a}_{u}"));
                        if err.abs() <= 3.0 * state.get(t, &format!("{s}_{a}_{u}")) {
                            bias_in[3 * k + i] += 1;
                        }
                    }
                }
            }
        }
    }
    let k = (M * 3) as f64;
    let (lo, hi) = (chi2(k, -1.959_964) / M as f64, chi2(k, 1.959_964) / M as f64);
    let steps = sums.len() as f64;
    let names = ["position", "velocity", "attitude"];
    eprintln!(
        "Monte Carlo, {M} seeds, {} update times from 10 s: 95 % bounds of the {M}-run mean NEES [{lo:.3}, {hi:.3}]",
        sums.len()
    );
    let mut ok = true;
    for (b, name) in names.iter().enumerate() {
        let mean: f64 = sums.values().map(|s| s[b] / M as f64).sum::<f64>() / steps;
        let inside = sums.values().filter(|s| (lo..=hi).contains(&(s[b] / M as f64))).count() as f64 / steps;
        eprintln!(
            "  {name:<9} time-averaged NEES {mean:.3} (d = 3), per-time mean inside the bounds at {:.1} % of the times",
            100.0 * inside
        );
        ok &= (lo..=hi).contains(&mean);
    }
    let labels = ["gyro x", "gyro y", "gyro z", "accel x", "accel y", "accel z"];
    for (i, l) in labels.iter().enumerate() {
        let frac = bias_in[i] as f64 / bias_n as f64;
        eprintln!(
            "  {l} bias estimate within 3σ of imu/errors: {:.1} % of {bias_n} samples after 120 s",
            100.0 * frac
        );
        ok &= frac >= 0.95;
    }
    assert!(ok, "the filter is inconsistent (see the table above)");
}
