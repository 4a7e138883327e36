//! Every term of the error model against its closed form or its statistics (SPEC §4).
//!
//! Statistical tolerances are derived from the sample count, never tuned: a variance estimated
//! from n independent zero-mean Gaussian values has standard error σ²√(2/n); a mean σ/√n; a
//! correlated series uses its effective count (stated where used). Every such check allows
//! k = 5 standard errors, so a correct model fails one with probability < 6e-7, and the seeds are
//! fixed, so the outcome is reproducible.

// Axis loops index several parallel arrays; configs are built by changing a default one field
// at a time, which reads as the list of terms a test switches on.
#![allow(clippy::needless_range_loop, clippy::field_reassign_with_default)]

use strapsim_imu::rng::Xoshiro256pp;
use strapsim_imu::units::*;
use strapsim_imu::{
    ImuConfig, ImuErrorModel, ImuStage, ModelError, Quantization, TemperatureProfile, TriadConfig, Vibration,
};
use strapsim_protocol::{Either, ImuErrorsSample, ImuSample, SampleHeader, Stage, flags};

const K: f64 = 5.0;

fn sample(k: u64, period_ns: i64, w: [f64; 3], f: [f64; 3]) -> ImuSample {
    ImuSample {
        header: SampleHeader::new(k, (k as i64 + 1) * period_ns),
        gyro_rad_s: w,
        accel_m_s2: f,
        temperature_c: 25.0,
    }
}

/// Runs `n` samples at `rate_hz` through a model of `cfg`; `input(k)` gives (ω, f) of sample k.
fn run(
    cfg: &ImuConfig,
    seed: u64,
    rate_hz: f64,
    n: usize,
    input: impl Fn(usize) -> ([f64; 3], [f64; 3]),
) -> Vec<ImuSample> {
    let mut m = ImuErrorModel::new(cfg, seed, rate_hz).unwrap();
    let period_ns = (1e9 / rate_hz).round() as i64;
    (0..n)
        .map(|k| {
            let (w, f) = input(k);
            m.process(&sample(k as u64, period_ns, w, f))
        })
        .collect()
}

fn still(_: usize) -> ([f64; 3], [f64; 3]) {
    ([0.0; 3], [0.0; 3])
}

fn gyro_only(t: TriadConfig) -> ImuConfig {
    let mut c = ImuConfig::default();
    c.gyro.triad = t;
    c
}

fn variance_about_zero(xs: impl Iterator<Item = f64>) -> (f64, usize) {
    let (mut s, mut n) = (0.0, 0usize);
    for x in xs {
        s += x * x;
        n += 1;
    }
    (s / n as f64, n)
}

#[test]
fn white_noise_sigma_is_the_density_over_root_dt_at_any_rate() {
    for (rate, n) in [(100.0, 200_000usize), (400.0, 200_000)] {
        let mut c = ImuConfig::default();
        c.gyro.triad.white_noise = [1e-3, 2e-3, 5e-4];
        c.accel.triad.white_noise = [0.01 * M_S_SQRT_H, 0.0, 400.0 * UG_SQRT_HZ];
        let out = run(&c, 1, rate, n, still);
        let dt: f64 = 1.0 / rate;
        let cases = [
            (c.gyro.triad.white_noise[0], out.iter().map(|s| s.gyro_rad_s[0]).collect::<Vec<_>>()),
            (c.gyro.triad.white_noise[1], out.iter().map(|s| s.gyro_rad_s[1]).collect()),
            (c.gyro.triad.white_noise[2], out.iter().map(|s| s.gyro_rad_s[2]).collect()),
            (c.accel.triad.white_noise[0], out.iter().map(|s| s.accel_m_s2[0]).collect()),
            (c.accel.triad.white_noise[2], out.iter().map(|s| s.accel_m_s2[2]).collect()),
        ];
        for (density, xs) in cases {
            let sigma2 = density * density / dt;
            let (v, n) = variance_about_zero(xs.iter().copied());
            assert!(
                (v - sigma2).abs() < K * sigma2 * (2.0 / n as f64).sqrt(),
                "rate {rate}: var {v} vs {sigma2}"
            );
            // White: the lag-1 correlation is 0 within its standard error 1/√n.
            let r1: f64 = xs.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (n as f64 * v);
            assert!(r1.abs() < K / (n as f64).sqrt(), "lag-1 correlation {r1}");
        }
        assert!(out.iter().all(|s| s.accel_m_s2[1] == 0.0), "an axis without noise stays exact");
    }
}

#[test]
fn rate_random_walk_variance_grows_as_k_squared_t() {
    // M independent walks (200 seeds × 3 gyro + 3 accel axes), 1000 samples at 100 Hz each.
    // The emitted average of sample k (interval ending at t_k) has variance K²(t_k − 2Δt/3)
    // (the walk at t_{k−1} plus the in-interval part, K²Δt/3); the difference of consecutive
    // averages has variance (2/3)K²Δt. Standard error of each variance: σ²√(2/M).
    let kg = 1e-4;
    let ka = 2e-3;
    let mut c = ImuConfig::default();
    c.gyro.triad.rate_random_walk = [kg; 3];
    c.accel.triad.rate_random_walk = [ka; 3];
    let (rate, n, seeds) = (100.0, 1000usize, 200u64);
    let dt = 1.0 / rate;
    let checks = [9usize, 99, 499, 999];
    let mut at = vec![0.0; checks.len()];
    let mut diff = 0.0;
    let mut m = 0usize;
    for seed in 0..seeds {
        let out = run(&c, seed, rate, n, still);
        for axis in 0..3 {
            for (xs, k2) in [
                (out.iter().map(|s| s.gyro_rad_s[axis]).collect::<Vec<_>>(), kg * kg),
                (out.iter().map(|s| s.accel_m_s2[axis]).collect(), ka * ka),
            ] {
                for (j, &k) in checks.iter().enumerate() {
                    at[j] += xs[k] * xs[k] / k2;
                }
                diff += (xs[n - 1] - xs[n - 2]).powi(2) / k2;
                m += 1;
            }
        }
    }
    let se = (2.0 / m as f64).sqrt();
    for (j, &k) in checks.iter().enumerate() {
        let t_k = (k + 1) as f64 * dt;
        let expected = t_k - 2.0 * dt / 3.0;
        let v = at[j] / m as f64;
        assert!((v / expected - 1.0).abs() < K * se, "t = {t_k}: var/K² = {v}, expected {expected}");
    }
    let v = diff / m as f64;
    assert!((v / (2.0 * dt / 3.0) - 1.0).abs() < K * se, "increment var/K² = {v}");
}

/// Exact interval-average autocovariance of a Gauss–Markov process (σ, τ) at lag n, Δt/τ = x.
fn gm_autocov(sigma: f64, x: f64, n: i64) -> f64 {
    let n = n.abs();
    if n == 0 {
        2.0 * sigma * sigma * (x - 1.0 + (-x).exp()) / (x * x)
    } else {
        sigma * sigma * (-(n - 1) as f64 * x).exp() * (1.0 - (-x).exp()).powi(2) / (x * x)
    }
}

/// Bartlett's large-N standard errors, for a Gaussian series with autocovariance `g`, of the
/// variance estimate (√((2/N)Σ_h γ_h²)) and of the lag-k autocorrelation estimate
/// (√((1/N)Σ_j ρ²_{j+k} + ρ_{j−k}ρ_{j+k} + 2ρ²_kρ²_j − 4ρ_kρ_jρ_{j+k})), sums truncated where
/// the terms vanish.
fn bartlett(g: impl Fn(i64) -> f64, k: i64, n: f64, reach: i64) -> (f64, f64) {
    let r = |h: i64| g(h) / g(0);
    let var_var: f64 = (-reach..=reach).map(|h| g(h) * g(h)).sum::<f64>() * 2.0 / n;
    let var_rho: f64 = (-reach..=reach)
        .map(|j| {
            r(j + k).powi(2) + r(j - k) * r(j + k) + 2.0 * r(k).powi(2) * r(j).powi(2)
                - 4.0 * r(k) * r(j) * r(j + k)
        })
        .sum::<f64>()
        / n;
    (var_var.sqrt(), var_rho.sqrt())
}

#[test]
fn gauss_markov_tends_to_variance_sigma_squared_and_correlation_e_minus_1_at_tau() {
    // τ = 100 samples: the interval averages have variance σ²(1 − Δt/(3τ) + …) and lag-τ
    // correlation e^{−1}(1 + O(Δt/τ)); the test compares with the exact values, which are within
    // 0.5 % and 1.1 % of σ² and e^{−1}. Pooled over 400 independent streams (seeds) of 2000
    // samples, standard errors by Bartlett's formulas with the exact autocovariance.
    let (sigma, tau, rate) = (0.7, 1.0, 100.0);
    let lag = 100i64;
    let x = 1.0 / rate / tau;
    let mut c = ImuConfig::default();
    c.gyro.triad.bias_instability = [sigma, 0.0, 0.0];
    c.gyro.triad.bias_instability_tau_s = [tau; 3];
    let (mut s0, mut s_lag, mut n_tot) = (0.0, 0.0, 0usize);
    for seed in 0..400u64 {
        let xs: Vec<f64> = run(&c, seed, rate, 2000, still).iter().map(|s| s.gyro_rad_s[0]).collect();
        s0 += xs.iter().map(|x| x * x).sum::<f64>();
        s_lag += xs.windows(lag as usize + 1).map(|w| w[0] * w[lag as usize]).sum::<f64>();
        n_tot += xs.len();
    }
    let n = n_tot as f64;
    let g = |h: i64| gm_autocov(sigma, x, h);
    let (se_var, se_rho) = bartlett(g, lag, n, 4000);
    let var = s0 / n;
    assert!((g(0) / (sigma * sigma) - 1.0).abs() < 0.005);
    assert!((var - g(0)).abs() < K * se_var, "var {var} vs {} ± {}", g(0), K * se_var);
    let rho_exact = g(lag) / g(0);
    assert!((rho_exact / (-1f64).exp() - 1.0).abs() < 0.011);
    let rho = s_lag / (n * var);
    assert!((rho - rho_exact).abs() < K * se_rho, "ρ(τ) = {rho}, expected {rho_exact} ± {}", K * se_rho);
}

#[test]
fn gauss_markov_interval_averages_have_their_exact_variance_and_correlation() {
    // τ = 3 samples (Δt/τ = 1/3): here the averaging matters (variance ≈ 0.90 σ²). Exact
    // variance and lag-1, lag-3 correlations, Bartlett standard errors.
    let (sigma, tau, rate) = (2e-4, 0.03, 100.0);
    let mut c = ImuConfig::default();
    c.accel.triad.bias_instability = [sigma; 3];
    c.accel.triad.bias_instability_tau_s = [tau; 3];
    let x: f64 = 1.0 / rate / tau;
    let g = |h: i64| gm_autocov(sigma, x, h);
    let out = run(&c, 3, rate, 300_000, still);
    for axis in 0..3 {
        let xs: Vec<f64> = out.iter().map(|s| s.accel_m_s2[axis]).collect();
        let n = xs.len() as f64;
        let (var, _) = variance_about_zero(xs.iter().copied());
        for lag in [1i64, 3] {
            let (se_var, se_rho) = bartlett(g, lag, n, 200);
            assert!((var - g(0)).abs() < K * se_var, "axis {axis}: var {var} vs {}", g(0));
            let rho = xs.windows(lag as usize + 1).map(|w| w[0] * w[lag as usize]).sum::<f64>() / (n * var);
            let rho_exact = g(lag) / g(0);
            assert!((rho - rho_exact).abs() < K * se_rho, "axis {axis} lag {lag}: ρ {rho} vs {rho_exact}");
        }
    }
}

#[test]
fn sum_of_emitted_increments_equals_the_quantized_cumulative_increment_at_every_sample() {
    // Dyadic numbers make every operation exact: Δt = 2⁻⁷ s, LSB q = 2⁻²⁰ rad, rates are
    // multiples of 2⁻²⁴ rad/s. Then the cumulative true angle θ_k is exact, and the emitted
    // increments, in LSBs, must sum to ⌊θ_k/q + ½⌋ at every k (ties included): no drift, ever.
    let q = 2f64.powi(-20);
    let rate = 128.0;
    let dt = 1.0 / rate;
    let mut c =
        gyro_only(TriadConfig { quantization: Quantization::Increment([q; 3]), ..TriadConfig::default() });
    c.accel.triad.quantization = Quantization::Increment([q; 3]);
    let mut r = Xoshiro256pp::from_key(99);
    let inputs: Vec<[f64; 3]> = (0..20_000)
        .map(|_| core::array::from_fn(|_| ((r.next_u64() >> 40) as i64 - (1 << 23)) as f64 * 2f64.powi(-24)))
        .collect();
    let out = run(&c, 0, rate, inputs.len(), |k| (inputs[k], inputs[k]));
    for axis in 0..3 {
        let (mut theta, mut emitted_gyro, mut emitted_accel) = (0.0f64, 0i64, 0i64);
        for (k, s) in out.iter().enumerate() {
            theta += inputs[k][axis] * dt;
            let lsbs = [s.gyro_rad_s[axis] * dt / q, s.accel_m_s2[axis] * dt / q];
            for n in lsbs {
                assert_eq!(n, n.round(), "an emitted increment is a whole number of LSBs");
            }
            emitted_gyro += lsbs[0] as i64;
            emitted_accel += lsbs[1] as i64;
            let quantized = (theta / q + 0.5).floor() as i64;
            assert_eq!(emitted_gyro, quantized, "gyro axis {axis}, sample {k}");
            assert_eq!(emitted_accel, quantized, "accel axis {axis}, sample {k}");
        }
    }
}

#[test]
fn quantization_error_of_any_window_is_below_one_lsb() {
    // Carried residual: over any window of m samples the emitted and the true increments differ
    // by less than one LSB (|r| ≤ q/2 at both ends), so a constant rate is resolved to q/(mΔt):
    // the −1 slope of the Allan deviation. Here with a rate that is not a multiple of the LSB.
    let q = 1e-6;
    let rate = 100.0;
    let dt = 1.0 / rate;
    let c =
        gyro_only(TriadConfig { quantization: Quantization::Increment([q; 3]), ..TriadConfig::default() });
    let w = [1.234_567e-5, -0.3, 7.77e-3];
    let out = run(&c, 0, rate, 5000, |_| (w, [0.0; 3]));
    for axis in 0..3 {
        let inc: Vec<f64> = out.iter().map(|s| s.gyro_rad_s[axis] * dt).collect();
        for m in [1usize, 10, 100, 1000] {
            for start in (0..inc.len() - m).step_by(97) {
                let got: f64 = inc[start..start + m].iter().sum();
                let truth = w[axis] * dt * m as f64;
                assert!((got - truth).abs() < q * (1.0 + 1e-6), "axis {axis} m {m}: {got} vs {truth}");
            }
        }
    }
}

#[test]
fn rate_resolution_quantizes_to_multiples_of_the_resolution() {
    let res = 1.0 / 131.0 * DEG;
    let c = gyro_only(TriadConfig { quantization: Quantization::Rate([res; 3]), ..TriadConfig::default() });
    let out = run(&c, 0, 200.0, 1000, |k| ([0.1 * (k as f64 * 0.01).sin(), 0.05, -0.2], [0.0; 3]));
    for s in &out {
        for v in s.gyro_rad_s {
            let n = v / res;
            assert!((n - n.round()).abs() < 1e-9, "{v} is not a multiple of the resolution");
        }
    }
}

#[test]
fn scale_factor_misalignment_g_sensitivity_and_g2_act_exactly_on_constant_inputs() {
    // No noise: the output is the formula, evaluated in the model's order, bit for bit.
    let s = [0.0294, 0.0137, -0.0162];
    let m = [[0.0, 1e-3, -2e-3], [3e-4, 0.0, 5e-4], [-7e-4, 6e-4, 0.0]];
    let g = [[1e-5, 2e-6, -3e-6], [4e-6, -5e-5, 6e-6], [7e-6, 8e-6, 9e-5]];
    let g2 = [1e-7, -2e-7, 3e-7];
    let sa = [2.1e-3, 8e-4, -2e-4];
    let ma = [[0.0, 3.3e-4, -2.5e-4], [-2.5e-4, 0.0, 2.8e-4], [2.8e-4, 3.3e-4, 0.0]];
    let mut c = ImuConfig::default();
    c.gyro.triad.scale_factor = s;
    c.gyro.triad.misalignment = m;
    c.gyro.g_sensitivity = g;
    c.gyro.g2_sensitivity = g2;
    c.accel.triad.scale_factor = sa;
    c.accel.triad.misalignment = ma;
    let w = [0.1, -0.2, 0.3];
    let f = [1.5, 2.5, -9.8];
    let out = run(&c, 5, 100.0, 10, |_| (w, f));
    // Row i of A = I + S + M, times v, left to right.
    let row = |s: &[f64; 3], m: &[[f64; 3]; 3], v: &[f64; 3], i: usize| {
        let a: [f64; 3] = core::array::from_fn(|j| if j == i { 1.0 + s[i] } else { m[i][j] });
        a[0] * v[0] + a[1] * v[1] + a[2] * v[2]
    };
    let mut eg: [f64; 3] =
        core::array::from_fn(|i| row(&s, &m, &w, i) + (g[i][0] * f[0] + g[i][1] * f[1] + g[i][2] * f[2]));
    eg[0] += g2[0] * f[0] * f[2];
    eg[1] += g2[1] * f[1] * f[2];
    eg[2] += g2[2] * f[2] * f[1];
    let ea: [f64; 3] = core::array::from_fn(|i| row(&sa, &ma, &f, i));
    for o in &out {
        assert_eq!(o.gyro_rad_s, eg);
        assert_eq!(o.accel_m_s2, ea);
    }
    // And the same in closed form to rounding, as a check of the formula itself.
    assert!(
        (eg[2]
            - (0.9838 * 0.3 - 7e-4 * 0.1 - 6e-4 * 0.2 + 7e-6 * 1.5 + 8e-6 * 2.5 - 9e-5 * 9.8
                + 3e-7 * -9.8 * 2.5))
            .abs()
            < 1e-15
    );
}

#[test]
fn fixed_bias_adds_exactly() {
    let mut c = ImuConfig::default();
    c.gyro.triad.bias = [0.15 * DEG_H, 0.09 * DEG_H, 0.12 * DEG_H];
    c.accel.triad.bias = [MG, -2.0 * MG, 0.5 * MG];
    let w = [0.25, 0.5, -1.0];
    let f = [0.0, 0.0, -9.8];
    for o in run(&c, 0, 100.0, 5, |_| (w, f)) {
        assert_eq!(o.gyro_rad_s, core::array::from_fn(|i| w[i] + c.gyro.triad.bias[i]));
        assert_eq!(o.accel_m_s2, core::array::from_fn(|i| f[i] + c.accel.triad.bias[i]));
    }
}

#[test]
fn run_to_run_bias_is_constant_in_a_run_and_has_its_sigma_across_seeds() {
    // 2000 seeds × 3 axes = 6000 independent draws: variance standard error σ²√(2/6000).
    let sigma = 3e-5;
    let mut c = ImuConfig::default();
    c.gyro.triad.bias_run_to_run = [sigma; 3];
    let mut draws = Vec::new();
    for seed in 0..2000 {
        let out = run(&c, seed, 100.0, 3, still);
        assert_eq!(out[0].gyro_rad_s, out[2].gyro_rad_s, "constant within the run");
        draws.extend(out[0].gyro_rad_s);
    }
    let (v, n) = variance_about_zero(draws.into_iter());
    assert!((v - sigma * sigma).abs() < K * sigma * sigma * (2.0 / n as f64).sqrt(), "var {v}");
}

#[test]
fn lever_arm_on_a_constant_spin_gives_the_centripetal_acceleration() {
    // ω = [0, 0, Ω]: an accelerometer at r senses −Ω² times the component of r normal to the
    // spin axis, along its own axis.
    let omega = 3.0;
    let mut c = ImuConfig::default();
    c.accel.lever_arm_m = [[0.1, 0.05, 0.0], [0.3, 0.2, 0.0], [0.4, 0.0, 0.1]];
    let f = [0.0, 0.0, -9.80665];
    let out = run(&c, 0, 100.0, 50, |_| ([0.0, 0.0, omega], f));
    for o in &out {
        assert!((o.accel_m_s2[0] - (-omega * omega * 0.1)).abs() < 1e-14);
        assert!((o.accel_m_s2[1] - (-omega * omega * 0.2)).abs() < 1e-14);
        assert!((o.accel_m_s2[2] - f[2]).abs() < 1e-14);
    }
}

#[test]
fn lever_arm_is_exact_for_a_constant_angular_acceleration() {
    // ω(t) = α t about z, r = [0.1, 0, 0] for all accelerometers: the interval averages are
    // f_x = −0.1·avg(ω²) = −0.1(ω̄² + α²Δt²/12) and f_y = 0.1 α (tangential), from the second
    // sample on (the first has no ω̇ history and assumes ω̇ = 0).
    let (alpha, rate) = (0.5, 50.0);
    let dt = 1.0 / rate;
    let mut c = ImuConfig::default();
    c.accel.lever_arm_m = [[0.1, 0.0, 0.0]; 3];
    let wbar = |k: usize| alpha * ((k as f64 + 1.0) * dt - 0.5 * dt);
    let out = run(&c, 0, rate, 500, |k| ([0.0, 0.0, wbar(k)], [0.0; 3]));
    for (k, o) in out.iter().enumerate().skip(1) {
        let ex = -0.1 * (wbar(k).powi(2) + alpha * alpha * dt * dt / 12.0);
        assert!(
            (o.accel_m_s2[0] - ex).abs() < 1e-12 * (1.0 + ex.abs()),
            "k {k}: {} vs {ex}",
            o.accel_m_s2[0]
        );
        assert!((o.accel_m_s2[1] - 0.1 * alpha).abs() < 1e-12, "k {k}: tangential {}", o.accel_m_s2[1]);
    }
}

#[test]
fn lever_arm_tangential_term_is_exact_for_a_quadratic_rate() {
    // ω(t) = α t + β t²: the three-point difference of the averages gives the interval average
    // of ω̇, α + 2β t_mid, exactly (from the third sample on).
    let (alpha, beta, rate) = (0.5, 0.2, 100.0);
    let dt: f64 = 1.0 / rate;
    let mut c = ImuConfig::default();
    c.accel.lever_arm_m = [[0.1, 0.0, 0.0]; 3];
    // Interval average of ω over ((k)Δt, (k+1)Δt].
    let wbar = |k: usize| {
        let (a, b) = (k as f64 * dt, (k as f64 + 1.0) * dt);
        (alpha * (b * b - a * a) / 2.0 + beta * (b.powi(3) - a.powi(3)) / 3.0) / dt
    };
    let out = run(&c, 0, rate, 300, |k| ([0.0, 0.0, wbar(k)], [0.0; 3]));
    for (k, o) in out.iter().enumerate().skip(2) {
        let t_mid = (k as f64 + 0.5) * dt;
        let expected = 0.1 * (alpha + 2.0 * beta * t_mid);
        assert!((o.accel_m_s2[1] - expected).abs() < 1e-11, "k {k}: {} vs {expected}", o.accel_m_s2[1]);
    }
}

#[test]
fn temperature_polynomials_act_at_the_given_delta_t() {
    // Dyadic coefficients and ΔT = 16 °C make both polynomials exact in any evaluation order.
    let mut c = ImuConfig::default();
    c.gyro.triad.bias_temp_poly = [[0.5, 0.25, 0.125], [0.0; 3], [-1.0, 0.0, 0.0625]];
    c.gyro.triad.scale_factor_temp_poly =
        [[2f64.powi(-10), 2f64.powi(-14), 2f64.powi(-20)], [0.0; 3], [0.0; 3]];
    c.accel.triad.bias_temp_poly = [[0.0, 0.0, 2f64.powi(-12)]; 3];
    let mut m = ImuErrorModel::new(&c, 0, 100.0).unwrap();
    let dt_c = 16.0;
    let o = m.step(&sample(0, 10_000_000, [1.0, 0.0, 0.0], [0.0; 3]), 25.0 + dt_c);
    let poly = |p: [f64; 3]| p[0] * dt_c + p[1] * dt_c * dt_c + p[2] * dt_c * dt_c * dt_c;
    let sf = 1.0 + poly([2f64.powi(-10), 2f64.powi(-14), 2f64.powi(-20)]);
    assert_eq!(o.gyro_rad_s[0], sf * 1.0 + poly([0.5, 0.25, 0.125]));
    assert_eq!(o.gyro_rad_s[1], 0.0);
    assert_eq!(o.gyro_rad_s[2], poly([-1.0, 0.0, 0.0625]));
    assert_eq!(o.accel_m_s2, [poly([0.0, 0.0, 2f64.powi(-12)]); 3]);
    assert_eq!(o.temperature_c, 41.0);
    // At T0 every temperature term vanishes.
    let o = m.step(&sample(1, 10_000_000, [1.0, 0.0, 0.0], [0.0; 3]), 25.0);
    assert_eq!(o.gyro_rad_s, [1.0, 0.0, 0.0]);
}

#[test]
fn the_stage_takes_the_temperature_from_the_profile_and_copies_the_header() {
    let mut c = ImuConfig::default();
    c.temperature = TemperatureProfile::Ramp { start_s: 0.0, duration_s: 10.0, start_c: 20.0, end_c: 30.0 };
    c.gyro.triad.bias_temp_poly = [[1e-3, 0.0, 0.0]; 3];
    let mut st = ImuStage::new(&c, 0, 10.0).unwrap();
    let mut out = Vec::new();
    for k in 0..20u64 {
        let mut s = sample(k, 100_000_000, [0.0; 3], [0.0; 3]);
        s.header.origin_mono_ns = 1000 + k;
        st.step(&s, &mut |o| out.push(o)).unwrap();
    }
    assert_eq!(out.len(), 40);
    let errors: Vec<ImuErrorsSample> =
        out.iter().filter_map(|o| if let Either::Second(e) = o { Some(*e) } else { None }).collect();
    let out: Vec<ImuSample> =
        out.iter().filter_map(|o| if let Either::First(s) = o { Some(*s) } else { None }).collect();
    assert_eq!(out.len(), 20);
    for (e, o) in errors.iter().zip(&out) {
        assert_eq!(e.header, o.header);
        assert_eq!(e.temperature_c, o.temperature_c);
        assert_eq!(e.gyro_bias_temperature_rad_s[0], o.gyro_rad_s[0]);
    }
    for (k, o) in out.iter().enumerate() {
        let t = (k as f64 + 1.0) * 0.1;
        let temp = 20.0 + 10.0 * (t / 10.0).min(1.0);
        assert!((o.temperature_c - temp).abs() < 1e-12, "{} vs {temp}", o.temperature_c);
        assert!((o.gyro_rad_s[0] - 1e-3 * (temp - 25.0)).abs() < 1e-15);
        assert_eq!(
            o.header,
            SampleHeader {
                origin_mono_ns: 1000 + k as u64,
                ..SampleHeader::new(k as u64, (k as i64 + 1) * 100_000_000)
            }
        );
    }
    assert_eq!(st.delay_samples(), 0);
}

#[test]
fn the_stage_rejects_samples_off_its_rate() {
    let mut st = ImuStage::new(&ImuConfig::default(), 0, 100.0).unwrap();
    let mut sink = |_| {};
    st.step(&sample(0, 10_000_000, [0.0; 3], [0.0; 3]), &mut sink).unwrap();
    let skipped = ImuSample { header: SampleHeader::new(1, 40_000_000), ..Default::default() };
    let e = st.step(&skipped, &mut sink).unwrap_err().to_string();
    assert!(e.contains("not the sample period 0.01 s"), "{e}");
    // A period that is not a whole number of ns (300 Hz) rounds to ±1 ns: accepted.
    let mut st = ImuStage::new(&ImuConfig::default(), 0, 300.0).unwrap();
    for (k, t) in [3_333_333i64, 6_666_667, 10_000_000, 13_333_333].into_iter().enumerate() {
        st.step(&ImuSample { header: SampleHeader::new(k as u64, t), ..Default::default() }, &mut sink)
            .unwrap();
    }
}

#[test]
fn saturation_clips_flags_and_counts() {
    let mut c = ImuConfig::default();
    c.gyro.triad.range = [1.0, 2.0, f64::INFINITY];
    c.accel.triad.range = [20.0; 3];
    let inputs =
        [([0.5, 0.5, 0.5], [0.0; 3]), ([1.5, -2.5, 100.0], [0.0; 3]), ([-3.0, 0.0, 0.0], [0.0, 0.0, -25.0])];
    let out = run(&c, 0, 100.0, 3, |k| inputs[k]);
    assert_eq!(out[0].header.flags & flags::SATURATED, 0);
    assert_eq!(out[1].gyro_rad_s, [1.0, -2.0, 100.0]);
    assert_ne!(out[1].header.flags & flags::SATURATED, 0);
    assert_eq!(out[2].gyro_rad_s[0], -1.0);
    assert_eq!(out[2].accel_m_s2[2], -20.0);
    let mut m = ImuErrorModel::new(&c, 0, 100.0).unwrap();
    for (k, (w, f)) in inputs.iter().enumerate() {
        m.process(&sample(k as u64, 10_000_000, *w, *f));
    }
    let s = m.saturation();
    assert_eq!((s.samples, s.saturated_samples, s.gyro, s.accel), (3, 2, [2, 1, 0], [0, 0, 1]));
    assert_eq!(s.to_string(), "2 of 3 samples saturated (gyro x/y/z 2/1/0, accel x/y/z 0/0/1)");
}

#[test]
fn rate_ramp_adds_r_times_the_interval_centre() {
    let r = 1e-6;
    let c = gyro_only(TriadConfig { rate_ramp: [r, 0.0, -r], ..TriadConfig::default() });
    let out = run(&c, 0, 100.0, 1000, still);
    for (k, o) in out.iter().enumerate() {
        let t_mid = (k as f64 + 1.0) * 0.01 - 0.005;
        assert!((o.gyro_rad_s[0] - r * t_mid).abs() < 1e-20);
        assert!((o.gyro_rad_s[2] + r * t_mid).abs() < 1e-20);
    }
}

#[test]
fn vibration_adds_the_interval_average_of_its_sinusoid() {
    // A·sinc(πfΔt)·sin(2πf(t_k − Δt/2) + φ), over 5000 samples (several re-anchorings of the
    // phasor), to 1e-12 of the amplitude.
    let (f_hz, rate) = (7.3, 100.0);
    let v = Vibration {
        frequency_hz: f_hz,
        amplitude: [0.3, -0.1, 0.0],
        phase_rad: [30f64.to_radians(), 0.0, 0.0],
    };
    let mut c = ImuConfig::default();
    c.accel.triad.vibration = vec![v.clone()];
    let out = run(&c, 0, rate, 5000, still);
    let dt: f64 = 1.0 / rate;
    let h = std::f64::consts::PI * f_hz * dt;
    let sinc = h.sin() / h;
    for (k, o) in out.iter().enumerate() {
        let t_mid = (k as f64 + 1.0) * dt - 0.5 * dt;
        for i in 0..3 {
            let e =
                v.amplitude[i] * sinc * (2.0 * std::f64::consts::PI * f_hz * t_mid + v.phase_rad[i]).sin();
            assert!((o.accel_m_s2[i] - e).abs() < 1e-12, "k {k} axis {i}: {} vs {e}", o.accel_m_s2[i]);
        }
    }
}

fn full_config() -> ImuConfig {
    let mut c = ImuConfig::preset("stim300").unwrap();
    c.temperature = TemperatureProfile::Ramp { start_s: 0.0, duration_s: 100.0, start_c: 20.0, end_c: 40.0 };
    for t in [&mut c.gyro.triad, &mut c.accel.triad] {
        t.rate_random_walk = [1e-6; 3];
        t.rate_ramp = [1e-9; 3];
        t.bias_temp_poly = [[1e-6, 1e-8, 1e-10]; 3];
        t.scale_factor_temp_poly = [[1e-5, 1e-7, 1e-9]; 3];
        t.bias_run_to_run = [1e-5; 3];
        t.quantization = Quantization::Increment([1e-7; 3]);
        t.vibration = vec![Vibration { frequency_hz: 31.0, amplitude: [1e-3; 3], phase_rad: [0.0; 3] }];
    }
    c.gyro.g2_sensitivity = [1e-7; 3];
    c.accel.lever_arm_m = [[0.01, 0.02, -0.01]; 3];
    c
}

fn moving(k: usize) -> ([f64; 3], [f64; 3]) {
    let t = k as f64 * 0.01;
    ([0.1 * t.sin(), -0.05, 0.02 * (3.0 * t).cos()], [0.3 * t.cos(), 0.1, -9.8 + 0.01 * t])
}

#[test]
fn same_seed_gives_bit_identical_output_and_another_seed_does_not() {
    let c = full_config();
    let a = run(&c, 42, 100.0, 5000, moving);
    let b = run(&c, 42, 100.0, 5000, moving);
    let d = run(&c, 43, 100.0, 5000, moving);
    let bits = |v: &[ImuSample]| {
        v.iter()
            .flat_map(|s| s.gyro_rad_s.into_iter().chain(s.accel_m_s2))
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    let (ba, bd) = (bits(&a), bits(&d));
    let differ = ba.iter().zip(&bd).filter(|(x, y)| x != y).count();
    assert!(differ > ba.len() * 9 / 10, "only {differ} of {} values differ between seeds", ba.len());
}

#[test]
fn enabling_terms_on_other_axes_leaves_an_axis_unchanged() {
    let mut a = ImuConfig::default();
    a.gyro.triad.white_noise = [1e-3, 0.0, 0.0];
    a.gyro.triad.bias_instability = [1e-4, 0.0, 0.0];
    a.gyro.triad.bias_instability_tau_s = [10.0, 1.0, 1.0];
    let mut b = a.clone();
    b.gyro.triad.white_noise = [1e-3, 2e-3, 3e-3];
    b.gyro.triad.rate_random_walk = [0.0, 1e-5, 1e-5];
    b.gyro.triad.bias_instability = [1e-4, 1e-4, 0.0];
    b.gyro.triad.bias_run_to_run = [0.0, 1e-4, 1e-4];
    b.accel = full_config().accel;
    let ra = run(&a, 9, 100.0, 3000, still);
    let rb = run(&b, 9, 100.0, 3000, still);
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x.gyro_rad_s[0].to_bits(), y.gyro_rad_s[0].to_bits());
    }
}

#[test]
fn adding_a_term_on_the_same_axis_adds_exactly_its_own_contribution() {
    // With zero input every partial sum is exact, so white + GM must equal white alone plus GM
    // alone, bit for bit: the two terms draw from their own streams.
    let mut white = ImuConfig::default();
    white.gyro.triad.white_noise = [1e-3; 3];
    let mut gm = ImuConfig::default();
    gm.gyro.triad.bias_instability = [1e-4; 3];
    gm.gyro.triad.bias_instability_tau_s = [5.0; 3];
    let mut both = white.clone();
    both.gyro.triad.bias_instability = gm.gyro.triad.bias_instability;
    both.gyro.triad.bias_instability_tau_s = gm.gyro.triad.bias_instability_tau_s;
    let (w, g, b) = (
        run(&white, 4, 100.0, 2000, still),
        run(&gm, 4, 100.0, 2000, still),
        run(&both, 4, 100.0, 2000, still),
    );
    for k in 0..2000 {
        for i in 0..3 {
            assert_eq!(b[k].gyro_rad_s[i].to_bits(), (g[k].gyro_rad_s[i] + w[k].gyro_rad_s[i]).to_bits());
        }
    }
}

#[test]
fn every_preset_runs_on_a_moving_input_and_stays_finite() {
    for p in strapsim_imu::PRESETS {
        let c = ImuConfig::preset(p.name).unwrap();
        for o in run(&c, 1, 100.0, 2000, moving) {
            assert!(o.gyro_rad_s.iter().chain(&o.accel_m_s2).all(|v| v.is_finite()), "{}", p.name);
        }
    }
}

#[test]
fn the_model_rejects_bad_rates_and_out_of_domain_configs() {
    assert_eq!(ImuErrorModel::new(&ImuConfig::default(), 0, 0.0).unwrap_err(), ModelError::SampleRate(0.0));
    assert!(ImuErrorModel::new(&ImuConfig::default(), 0, f64::NAN).is_err());
    let mut c = ImuConfig::default();
    c.accel.triad.bias_instability = [1.0; 3];
    assert!(matches!(ImuErrorModel::new(&c, 0, 100.0), Err(ModelError::Config(_))));
    let mut c = ImuConfig::default();
    c.gyro.triad.white_noise = [-1.0, 0.0, 0.0];
    assert!(matches!(ImuErrorModel::new(&c, 0, 100.0), Err(ModelError::Config(_))));
}

#[test]
fn the_dispatched_build_gives_the_bits_of_the_portable_one() {
    let mut c = full_config();
    c.accel.lever_arm_m = [[0.01, 0.02, -0.01], [0.02, 0.01, 0.0], [0.0, -0.01, 0.03]];
    c.gyro.g_sensitivity = [[1e-5, 2e-6, 0.0], [0.0, 1e-5, 0.0], [3e-6, 0.0, 1e-5]];
    c.gyro.triad.range = [0.09; 3]; // gyro x reaches 0.1 rad/s: saturation as well
    let mut fast = ImuErrorModel::new(&c, 7, 100.0).unwrap();
    let mut portable = ImuErrorModel::new(&c, 7, 100.0).unwrap();
    for k in 0..20_000 {
        let (w, f) = moving(k);
        let ideal = sample(k as u64, 10_000_000, w, f);
        let temp = fast.temperature_at(&ideal);
        let a = fast.step(&ideal, temp);
        let b = portable.step_portable(&ideal, temp);
        assert_eq!(a.header, b.header, "sample {k}");
        for (x, y) in a.gyro_rad_s.iter().chain(&a.accel_m_s2).zip(b.gyro_rad_s.iter().chain(&b.accel_m_s2)) {
            assert_eq!(x.to_bits(), y.to_bits(), "sample {k}: {x:e} vs {y:e}");
        }
    }
    assert_eq!(fast.saturation(), portable.saturation());
    assert!(fast.saturation().saturated_samples > 0);
}

#[test]
fn recording_the_errors_leaves_the_measured_samples_bit_identical() {
    let c = full_config();
    let mut plain = ImuErrorModel::new(&c, 11, 100.0).unwrap();
    let mut recorded = ImuErrorModel::new(&c, 11, 100.0).unwrap();
    for k in 0..5000 {
        let (w, f) = moving(k);
        let ideal = sample(k as u64, 10_000_000, w, f);
        let a = plain.process(&ideal);
        let (b, e) = recorded.process_with_errors(&ideal);
        assert_eq!(a.header, b.header);
        for (x, y) in a.gyro_rad_s.iter().chain(&a.accel_m_s2).zip(b.gyro_rad_s.iter().chain(&b.accel_m_s2)) {
            assert_eq!(x.to_bits(), y.to_bits(), "sample {k}");
        }
        assert_eq!((e.header.seq, e.header.sim_time_ns), (b.header.seq, b.header.sim_time_ns));
        for i in 0..3 {
            let parts = e.gyro_bias_constant_rad_s[i]
                + e.gyro_bias_temperature_rad_s[i]
                + e.gyro_bias_gauss_markov_rad_s[i]
                + e.gyro_bias_random_walk_rad_s[i]
                + e.gyro_bias_ramp_rad_s[i];
            assert!((parts - e.gyro_bias_rad_s[i]).abs() <= 1e-15 * e.gyro_bias_rad_s[i].abs().max(1e-9));
            assert!(e.accel_bias_ramp_m_s2[i] != 0.0 && e.accel_bias_random_walk_m_s2[i] != 0.0);
        }
        // The systematic error is the measured value without the white noise, vibration and
        // quantization: within their size of measured − true.
        for i in 0..3 {
            let meas = b.gyro_rad_s[i] - w[i];
            assert!((meas - e.gyro_error_rad_s[i]).abs() < 0.1, "{meas} vs {}", e.gyro_error_rad_s[i]);
        }
    }
}

#[test]
fn without_scale_factor_misalignment_or_g_sensitivity_the_systematic_error_is_the_bias() {
    let mut c = ImuConfig::default();
    for t in [&mut c.gyro.triad, &mut c.accel.triad] {
        t.bias = [1e-4, -2e-4, 3e-4];
        t.bias_instability = [1e-5; 3];
        t.bias_instability_tau_s = [50.0; 3];
        t.rate_random_walk = [1e-6; 3];
    }
    let mut m = ImuErrorModel::new(&c, 3, 100.0).unwrap();
    for k in 0..1000 {
        let (w, f) = moving(k);
        let (_, e) = m.process_with_errors(&sample(k as u64, 10_000_000, w, f));
        for i in 0..3 {
            assert!((e.gyro_error_rad_s[i] - e.gyro_bias_rad_s[i]).abs() < 1e-16, "{k} {i}");
            assert!((e.accel_error_m_s2[i] - e.accel_bias_m_s2[i]).abs() < 1e-14, "{k} {i}");
            assert_eq!(e.gyro_bias_constant_rad_s[i], c.gyro.triad.bias[i]);
        }
    }
}
