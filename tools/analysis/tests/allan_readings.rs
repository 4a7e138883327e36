//! Line readings that never mislead: synthetic static records of known Q, N, B, K, R per case,
//! including mixtures where a Gauss–Markov hump or coarse quantization dominates and records
//! too short for K. Every reported reading must hold the true value (0 for a term the record
//! does not have) within its stated 3σ, and N must be within 10 % wherever it is reported.
//! Also the special functions and the new terms of the fit (eq. 3.24, 3.25).

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use strapsim_analysis::allan::{
    AllanCurve, AllanPoint, Identification, NoiseFit, TauSet, Term, bias_basis, cos_integral, fit,
    identify_with, oadev, sine_basis,
};

struct Gauss(ChaCha8Rng);

impl Gauss {
    fn new(seed: u64) -> Self {
        Gauss(ChaCha8Rng::seed_from_u64(seed))
    }
    fn uniform(&mut self) -> f64 {
        ((self.0.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A static record built term by term, at `rate` Hz, `len` samples.
struct Record {
    rate: f64,
    data: Vec<f64>,
    g: Gauss,
}

impl Record {
    fn new(rate: f64, len: usize, seed: u64) -> Self {
        Record { rate, data: vec![0.0; len], g: Gauss::new(seed) }
    }
    /// White rate noise of random walk coefficient `n` (unit·√s).
    fn white(mut self, n: f64) -> Self {
        let sd = n * self.rate.sqrt();
        for x in &mut self.data {
            *x += sd * self.g.next();
        }
        self
    }
    /// Rate random walk `k`, as interval averages of the Wiener process (see tests/allan.rs).
    fn random_walk(mut self, k: f64) -> Self {
        let tau0 = 1.0 / self.rate;
        let mut w = 0.0;
        for x in &mut self.data {
            let dw = k * tau0.sqrt() * self.g.next();
            *x += w + dw / 2.0 + k * (tau0 / 12.0).sqrt() * self.g.next();
            w += dw;
        }
        self
    }
    /// Rate ramp `r` (unit/s), interval averages.
    fn ramp(mut self, r: f64) -> Self {
        let tau0 = 1.0 / self.rate;
        for (i, x) in self.data.iter_mut().enumerate() {
            *x += r * (i as f64 + 0.5) * tau0;
        }
        self
    }
    /// First-order Gauss–Markov of standard deviation `sigma` and correlation time `tc`.
    fn gauss_markov(mut self, sigma: f64, tc: f64) -> Self {
        let a = (-1.0 / (self.rate * tc)).exp();
        let b = sigma * (1.0 - a * a).sqrt();
        let mut v = sigma * self.g.next();
        for x in &mut self.data {
            v = a * v + b * self.g.next();
            *x += v;
        }
        self
    }
    /// A sinusoid of amplitude `amp` and frequency `f`.
    fn sine(mut self, amp: f64, f: f64) -> Self {
        let tau0 = 1.0 / self.rate;
        for (i, x) in self.data.iter_mut().enumerate() {
            *x += amp * (2.0 * std::f64::consts::PI * f * i as f64 * tau0).sin();
        }
        self
    }
    /// Quantizes the cumulative angle to `lsb` and emits the differences (as an IMU does), with
    /// a constant rate `omega` beneath; with `dither`, uniform dither of one LSB (then Q = lsb/√6,
    /// else the quantization error is whatever the input makes it).
    fn quantize(mut self, lsb: f64, omega: f64, dither: bool) -> Self {
        let tau0 = 1.0 / self.rate;
        let (mut theta, mut last) = (0.0f64, 0.0f64);
        for x in &mut self.data {
            theta += (*x + omega) * tau0;
            let d = if dither { self.g.uniform() } else { 0.5 };
            let counts = (theta / lsb + d).floor();
            *x = (counts - last) * lsb / tau0 - omega;
            last = counts;
        }
        self
    }
    fn curve(&self) -> AllanCurve {
        oadev(&self.data, self.rate, &TauSet::Octave)
    }
}

/// True coefficients of a case, SI (0: the record does not have the term).
#[derive(Debug, Clone, Copy, Default)]
struct Truth {
    q: f64,
    n: f64,
    b: f64,
    k: f64,
    r: f64,
}

impl Truth {
    fn of(&self, t: Term) -> f64 {
        match t {
            Term::Quantization => self.q,
            Term::RandomWalk => self.n,
            Term::BiasInstability => self.b,
            Term::RateRandomWalk => self.k,
            Term::RateRamp => self.r,
        }
    }
}

/// The Done-when checks of every reading of a case; returns the readings and the fit.
fn check(case: &str, curve: &AllanCurve, truth: Truth) -> (Identification, NoiseFit) {
    let f = fit(curve);
    let id = identify_with(curve, &f);
    for r in &id.readings {
        let t = truth.of(r.term);
        match r.value {
            Some(v) => {
                let sd = v * r.rel_err.expect("a reading has its uncertainty");
                println!(
                    "{case}: {} = {v:.4e} ± {:.1}% (true {t:.4e}, {:.2}σ); fit {:.4e}",
                    r.term.symbol(),
                    100.0 * r.rel_err.unwrap(),
                    (v - t).abs() / sd,
                    f.value(r.term)
                );
                assert!(
                    (v - t).abs() <= 3.0 * sd,
                    "{case}: {:?} reads {v:e} ± {sd:e}, true {t:e}: {r:?}",
                    r.term
                );
                if r.term == Term::RandomWalk {
                    assert!((v / t - 1.0).abs() <= 0.1, "{case}: N {v:e} vs {t:e}");
                }
            }
            None => println!("{case}: {} not identifiable: {}", r.term.symbol(), r.note),
        }
    }
    (id, f)
}

#[test]
fn white_noise_quantization_and_rate_random_walk_are_read_where_they_dominate() {
    // Q dominates below ≈ 0.05 s, N to ≈ 30 s, K beyond.
    let (lsb, n, k) = (2e-5, 1e-4, 1e-5);
    let rec = Record::new(100.0, 400_000, 11).white(n).random_walk(k).quantize(lsb, 0.01, true);
    let truth = Truth { q: lsb / 6f64.sqrt(), n, k, ..Truth::default() };
    let (id, _) = check("Q+N+K", &rec.curve(), truth);
    assert!(id.value(Term::RandomWalk).is_some(), "{:?}", id.get(Term::RandomWalk));
    assert!(id.value(Term::RateRandomWalk).is_some(), "{:?}", id.get(Term::RateRandomWalk));
    assert_eq!(id.value(Term::BiasInstability), None, "{:?}", id.get(Term::BiasInstability));
}

#[test]
fn a_dominating_gauss_markov_hump_blocks_the_readings_on_its_flanks() {
    // σ_B 50× the white noise at τ = Tc: the hump (≈ 0.62 σ at 1.9 Tc) rises like K and falls
    // like N; neither is there, and no plateau either.
    let (n, sigma, tc) = (1e-4, 5e-4, 5.0);
    let rec = Record::new(50.0, 200_000, 12).white(n).gauss_markov(sigma, tc);
    let (id, _) = check("N+GM", &rec.curve(), Truth { n, ..Truth::default() });
    assert!(id.value(Term::RandomWalk).is_some(), "{:?}", id.get(Term::RandomWalk));
    assert!(id.get(Term::RandomWalk).region_tau_s.unwrap().1 < 2.0 * tc, "{:?}", id.get(Term::RandomWalk));
    for t in [Term::BiasInstability, Term::RateRandomWalk, Term::RateRamp] {
        assert_eq!(id.value(t), None, "{t:?}: {:?}", id.get(t));
    }
}

#[test]
fn coarse_quantization_without_dither_reads_no_false_line() {
    // An LSB 20× the white noise of one sample, a slow constant rate: the quantization error is
    // a sawtooth, not white; nothing may be read off it that is not in the record.
    let (lsb, n) = (1e-5, 5e-6);
    let rec = Record::new(100.0, 300_000, 13).white(n).quantize(lsb, 3.3e-4, false);
    // The quantizer of the IMU model: Q = lsb/√12 is what a preset's Q means.
    let (id, _) = check("coarse Q", &rec.curve(), Truth { q: lsb / 12f64.sqrt(), n, ..Truth::default() });
    assert!(id.get(Term::Quantization).note.contains("not white"), "{:?}", id.get(Term::Quantization));
    for t in [Term::BiasInstability, Term::RateRandomWalk, Term::RateRamp] {
        assert_eq!(id.value(t), None, "{t:?}: {:?}", id.get(t));
    }
}

#[test]
fn a_record_too_short_for_its_rate_random_walk_reports_no_k() {
    // N and K cross at τ = 3N²/K² = 120 s, a record of 400 s: K shows on the last two points.
    let n = 1e-3;
    let k = n * (3.0f64 / 120.0).sqrt();
    let rec = Record::new(100.0, 40_000, 14).white(n).random_walk(k);
    let (id, _) = check("short K", &rec.curve(), Truth { n, k, ..Truth::default() });
    assert!(id.value(Term::RandomWalk).is_some(), "{:?}", id.get(Term::RandomWalk));
    assert_eq!(id.value(Term::RateRandomWalk), None, "{:?}", id.get(Term::RateRandomWalk));
}

#[test]
fn white_noise_with_a_rate_ramp_and_rate_random_walk() {
    // N to ≈ 10 s, K to ≈ 300 s, R beyond, over 4000 s.
    let (n, k) = (1e-3, 5e-4);
    let r = k * (2.0f64 / (3.0 * 300.0)).sqrt();
    let rec = Record::new(50.0, 200_000, 15).white(n).random_walk(k).ramp(r);
    let (id, _) = check("N+K+R", &rec.curve(), Truth { n, k, r, ..Truth::default() });
    assert!(id.value(Term::RandomWalk).is_some(), "{:?}", id.get(Term::RandomWalk));
}

#[test]
fn a_sinusoid_is_fitted_and_reads_no_false_line() {
    let (n, amp, f) = (1e-4, 2e-3, 0.05);
    let rec = Record::new(50.0, 200_000, 16).white(n).sine(amp, f);
    let (id, fit) = check("N+sine", &rec.curve(), Truth { n, ..Truth::default() });
    let s = fit.sinusoid.expect("the fit finds the sinusoid");
    println!("sinusoid: {:.4e} at {:.4} Hz", s.amplitude, s.frequency_hz);
    assert!((s.frequency_hz / f).log10().abs() <= 1.0 / 12.0 + 1e-9, "{s:?}");
    assert!((s.amplitude / amp - 1.0).abs() < 0.3, "{s:?}");
    for t in [Term::Quantization, Term::BiasInstability, Term::RateRandomWalk, Term::RateRamp] {
        assert_eq!(id.value(t), None, "{t:?}: {:?}", id.get(t));
    }
}

#[test]
fn the_cosine_integral_and_the_bias_curve_match_their_references() {
    // Ci from Abramowitz & Stegun table 5.1 / DLMF 6.6.
    for (x, ci) in [
        (0.5, -0.177_784_078_806_612),
        (1.0, 0.337_403_922_900_968),
        (2.0, 0.422_980_828_774_865),
        (5.0, -0.190_029_749_656_644),
        (10.0, -0.045_456_433_004_455),
        (40.0, 0.019_020_007_896_208),
    ] {
        assert!((cos_integral(x) - ci).abs() < 1e-12, "Ci({x}) = {} vs {ci}", cos_integral(x));
    }
    // Eq. 3.24: tends to the plateau 2 ln 2/π for τ ≫ 1/f0, to 0 for τ ≪ 1/f0, continuous
    // across the switch between series and continued fraction (4x = 2).
    let plateau = 2.0 * std::f64::consts::LN_2 / std::f64::consts::PI;
    assert_eq!(bias_basis(None, 1.0), bias_basis(None, 1e6));
    assert!((bias_basis(None, 1.0) / plateau - 1.0).abs() < 1e-14);
    assert!((bias_basis(Some(1.0), 1e4) / plateau - 1.0).abs() < 1e-3);
    assert!(bias_basis(Some(1.0), 1e-4) < 1e-6);
    let x = 0.5 / std::f64::consts::PI;
    let (below, above) = (bias_basis(Some(1.0), x * (1.0 - 1e-9)), bias_basis(Some(1.0), x * (1.0 + 1e-9)));
    assert!((below - above).abs() < 1e-8, "{below} vs {above}");
    // Eq. 3.25 is zero at whole periods and peaks near τ = 0.371/f.
    assert!(sine_basis(2.0, 0.5) < 1e-30);
    let peak =
        (1..1000).map(|i| i as f64 * 1e-3).max_by(|a, b| sine_basis(1.0, *a).total_cmp(&sine_basis(1.0, *b)));
    assert!((peak.unwrap() - 0.371).abs() < 0.002, "{peak:?}");
}

#[test]
fn the_fit_recovers_the_exact_bias_instability_curve() {
    // A noise-free curve of N and eq. 3.24 with f0 = 0.01 Hz on the octave grid of 1e6 samples.
    let (n, b, f0, rate) = (1e-4, 2e-5, 0.01, 100.0);
    let samples = 1_000_000;
    let points = (0..18)
        .map(|j| {
            let m = 1usize << j;
            let tau = m as f64 / rate;
            let adev = (n * n / tau + b * b * bias_basis(Some(f0), tau)).sqrt();
            let err = 1.0 / (2.0 * (samples as f64 / m as f64 - 1.0)).sqrt();
            AllanPoint {
                m,
                tau_s: tau,
                adev,
                n: samples - 2 * m + 1,
                n_allantools: samples - 2 * m + 1,
                err,
                adev_err_allantools: adev / ((samples - 2 * m + 1) as f64).sqrt(),
            }
        })
        .collect();
    let curve = AllanCurve { rate_hz: rate, samples, mean: 0.0, points };
    let f = fit(&curve);
    println!("{f:?}");
    assert_eq!(f.bias_cutoff_hz, Some(f0));
    assert!((f.value(Term::BiasInstability) / b - 1.0).abs() < 1e-6);
    assert!((f.value(Term::RandomWalk) / n - 1.0).abs() < 1e-6);
    assert!(f.sinusoid.is_none());
}
