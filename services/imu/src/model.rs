//! The error model itself ([`ImuErrorModel`], pure) and its stage adapter ([`ImuStage`]).
//!
//! Per sample, in this order (SPEC §4, chapter eq. 3.4 and 3.6):
//!
//! ```text
//! gyro:   ω_m = (I + S_g + S_gT(T) + M_g)·ω + G_g·f + G2(f) + b_g + b_gT(T) + b_GM + b_RRW + R·t + n + vib
//! accel:  f_m,i = row_i(I + S_a + S_aT(T) + M_a)·(f + ω̇×r_i + ω×(ω×r_i) + (Δt²/12) ω̇×(ω̇×r_i))
//!                 + b_a + b_aT(T) + b_GM + b_RRW + R·t + n + vib
//! then    clip to ±range (flag, count), then quantize the cumulative increment.
//! ```
//!
//! What each term means for an interval-average sample (SPEC §1), and how exact it is:
//!
//! - Linear terms (scale factor, misalignment, G_g·f, biases): the average of a linear function
//!   is the function of the average: exact.
//! - G2(f) (products f_i f_j) and ω×(ω×r): applied to the interval averages, exact when f, ω
//!   are constant over the interval. The lever arm adds `(Δt²/12) ω̇×(ω̇×r)`, the average of the
//!   quadratic term for ω linear in time, so it is exact for ω linear over the interval.
//! - ω̇, from the ideal gyro samples (true rates): `(3ω̄_k − 4ω̄_{k−1} + ω̄_{k−2})/(2Δt)`. For ω
//!   quadratic in time over the last three intervals this is exactly the interval average of ω̇
//!   (= (ω(t_k) − ω(t_{k−1}))/Δt, the derivative at the interval's centre): the averages of a
//!   quadratic are the quadratic at the centres plus a constant, which the weights (summing to
//!   0) cancel. The second sample uses the two-point difference `(ω̄_k − ω̄_{k−1})/Δt` (exact for
//!   ω linear), the first assumes ω̇ = 0. Nothing is delayed: the stage stays 1:1.
//! - Temperature: T(t_k) of the profile is held over the interval (thermal time constants are
//!   minutes; the sample carries it in `temperature_c`).
//! - Rate ramp: the average of R·t over the interval is R·(t_k − Δt/2): exact.
//! - White noise, rate random walk, Gauss–Markov: see [`crate::process`] (exact joint draws of
//!   state and interval average).
//! - Vibration `A sin(2πf t + φ)`: its interval average is
//!   `A·sinc(πfΔt)·sin(2πf(t_k − Δt/2) + φ)`: exact. The phase advances by a rotation per sample
//!   and is recomputed from the time stamp every 1024 samples or whenever the step changes.
//! - Range: the sensor clips its rate; applied to the average (a sensor that clips inside the
//!   interval would clip less of the average).
//! - Quantization: the residual r (of the angle or velocity increment) is carried:
//!   `r += v·Δt; n = ⌊r/q + ½⌋; r −= n·q; emitted v = n·q/Δt`, so the emitted increments sum to
//!   the quantized cumulative increment ⌊θ_k/q + ½⌋ at every sample (rounding half up is what
//!   makes this hold through ties; ties-to-even would depend on the parity of the sum so far):
//!   the −1 slope of the Allan deviation.
//!   An output can exceed a clipped range by at most one LSB of rate.

use strapsim_protocol::{Either, ImuErrorsSample, ImuSample, Stage, StageError, flags};

use crate::calibration::Compensation;
use crate::config::{ImuConfig, Quantization, REFERENCE_TEMPERATURE_C, TemperatureProfile, TriadConfig};
use crate::process::{GaussMarkov, RandomWalk};
use crate::rng::{BANK_LANES, StreamBank, Term, Triad, Xoshiro256pp, Ziggurat};

/// Why a model cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The sample rate is not a finite number > 0.
    #[error("the sample rate must be a finite number > 0 Hz, found {0}")]
    SampleRate(f64),
    /// A configuration value is out of its domain (only possible for configs built in code: the
    /// TOML path validates everything).
    #[error("invalid IMU configuration: {0}")]
    Config(String),
}

/// How many samples were clipped to the measurement range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SaturationCounts {
    /// Samples processed.
    pub samples: u64,
    /// Samples with at least one clipped value (flagged [`flags::SATURATED`]).
    pub saturated_samples: u64,
    /// Clipped values per gyro axis.
    pub gyro: [u64; 3],
    /// Clipped values per accelerometer axis.
    pub accel: [u64; 3],
}

impl core::fmt::Display for SaturationCounts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let [gx, gy, gz] = self.gyro;
        let [ax, ay, az] = self.accel;
        write!(
            f,
            "{} of {} samples saturated (gyro x/y/z {gx}/{gy}/{gz}, accel x/y/z {ax}/{ay}/{az})",
            self.saturated_samples, self.samples
        )
    }
}

#[derive(Debug, Clone)]
struct Quantizer {
    residual: f64,
    lsb: f64,
    inv_lsb: f64,
    out: f64,
}

impl Quantizer {
    #[inline(always)]
    fn step(&mut self, v: f64, dt: f64) -> f64 {
        self.residual += v * dt;
        let n = round_half_up(self.residual * self.inv_lsb);
        self.residual -= n * self.lsb;
        n * self.out
    }
}

/// 1.5·2⁵²: adding and subtracting it rounds a double of magnitude < 2⁵¹ to the nearest integer
/// (ties to even) in IEEE arithmetic.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// ⌊y + ½⌋ in plain IEEE arithmetic and without a data-dependent branch (SSE2 has no rounding
/// instruction, `f64::floor` would be a library call, and a branch on the rounding direction
/// would be mispredicted half the time): t = nearest integer to y, ties to even, by the magic
/// constant; t is ⌊y + ½⌋ except at a tie rounded down (y − t = ½, exact), which gets 1 added.
#[inline(always)]
fn round_half_up(y: f64) -> f64 {
    if y.abs() < 2_251_799_813_685_248.0 {
        let t = (y + ROUND_MAGIC) - ROUND_MAGIC;
        if y - t == 0.5 { t + 1.0 } else { t }
    } else {
        libm::floor(y + 0.5)
    }
}

#[derive(Debug, Clone)]
struct Axis {
    /// σ per sample and the slot of the stream's variate in [`TriadModel::streams`].
    white: Option<(f64, usize)>,
    gm: Option<(GaussMarkov, usize)>,
    rw: Option<(RandomWalk, usize)>,
    ramp: f64,
    quant: Option<Quantizer>,
    range: f64,
}

/// One sinusoid; the phasor (sin θ, cos θ) of θ = 2πf(t_k − Δt/2).
#[derive(Debug, Clone)]
struct Sinusoid {
    omega: f64,
    /// Per axis `A·sinc·cos φ` and `A·sinc·sin φ`.
    c: [f64; 3],
    s: [f64; 3],
    sin: f64,
    cos: f64,
    sin_d: f64,
    cos_d: f64,
    step_ns: i64,
    last_ns: i64,
    count: u32,
}

impl Sinusoid {
    const REANCHOR: u32 = 1024;

    fn new(v: &crate::config::Vibration, dt: f64) -> Self {
        let omega = 2.0 * core::f64::consts::PI * v.frequency_hz;
        let h = 0.5 * omega * dt;
        let sinc = if h == 0.0 { 1.0 } else { libm::sin(h) / h };
        let mut c = [0.0; 3];
        let mut s = [0.0; 3];
        for i in 0..3 {
            let (sp, cp) = libm::sincos(v.phase_rad[i]);
            c[i] = v.amplitude[i] * sinc * cp;
            s[i] = v.amplitude[i] * sinc * sp;
        }
        Sinusoid {
            omega,
            c,
            s,
            sin: 0.0,
            cos: 1.0,
            sin_d: 0.0,
            cos_d: 1.0,
            step_ns: i64::MIN,
            last_ns: 0,
            count: 0,
        }
    }

    /// To the sample at `t_ns`, whose interval's centre is `t_mid` = t_k − Δt/2 (s).
    #[inline]
    fn advance(&mut self, t_ns: i64, t_mid: f64) {
        let step = t_ns.wrapping_sub(self.last_ns);
        if self.count == 0 || step != self.step_ns || self.count >= Self::REANCHOR {
            let theta = self.omega * t_mid;
            (self.sin, self.cos) = libm::sincos(theta);
            if step != self.step_ns {
                self.step_ns = step;
                (self.sin_d, self.cos_d) = libm::sincos(self.omega * strapsim_protocol::ns_to_s(step));
            }
            self.count = 1;
        } else {
            let (s, c) = (self.sin, self.cos);
            self.sin = s * self.cos_d + c * self.sin_d;
            self.cos = c * self.cos_d - s * self.sin_d;
            self.count += 1;
        }
        self.last_ns = t_ns;
    }
}

#[derive(Debug, Clone)]
struct TriadModel {
    /// I + S + M; the diagonal at the current temperature is in [`Terms::diag`].
    a: [[f64; 3]; 3],
    /// The temperature terms, six lanes (bias of axes 0..3, then 1 + s of axes 0..3): lane l at
    /// ΔT is `base[l] + ΔT·(c[0][l] + ΔT·(c[1][l] + ΔT·c[2][l]))`. Laid out by coefficient so
    /// that the six evaluations per sample run side by side.
    temp: TempPoly,
    /// Whether there are temperature terms. A flag next to an unused `temp` rather than an
    /// `Option<TempPoly>`: the Option measured 3–7 % slower in the benchmark (every term on).
    has_temp: bool,
    last_temp: f64,
    /// The terms at `last_temp` (at any temperature without temperature terms).
    terms: Terms,
    /// The fixed bias plus the run-to-run constant drawn for this run.
    bias_constant: [f64; 3],
    axes: [Axis; 3],
    /// The random streams of the enabled stochastic terms; each draws one standard normal per
    /// sample, all together.
    streams: StreamBank,
    vib: Vec<Sinusoid>,
}

/// The temperature-dependent terms of a triad at one temperature: the bias (fixed +
/// run-to-run + B_T(T)) and the diagonal 1 + s + S_T(T) of the sensor matrix. A step computes
/// them into registers and uses them from there: written to memory and read back at once they
/// would cost a store-forwarding stall per wide load (15 ns a sample, measured).
#[derive(Debug, Clone, Copy)]
struct Terms {
    bias: [f64; 3],
    diag: [f64; 3],
}

#[derive(Debug, Clone)]
struct TempPoly {
    base: [f64; 6],
    c: [[f64; 6]; 3],
}

impl TempPoly {
    fn new(bias: &[f64; 3], sf: &[f64; 3], bias_poly: &[[f64; 3]; 3], sf_poly: &[[f64; 3]; 3]) -> TempPoly {
        let lane = |l: usize| if l < 3 { (bias[l], bias_poly[l]) } else { (sf[l - 3], sf_poly[l - 3]) };
        TempPoly {
            base: core::array::from_fn(|l| lane(l).0),
            c: core::array::from_fn(|k| core::array::from_fn(|l| lane(l).1[k])),
        }
    }

    /// The six lanes at ΔT = `x` (Horner; the same operations per lane as one polynomial alone).
    #[inline(always)]
    fn at(&self, x: f64) -> [f64; 6] {
        let c = &self.c;
        core::array::from_fn(|l| self.base[l] + x * (c[0][l] + x * (c[1][l] + x * c[2][l])))
    }
}

impl TriadModel {
    fn new(cfg: &TriadConfig, triad: Triad, seed: u64, dt: f64) -> TriadModel {
        let mut bias = cfg.bias;
        let mut streams = Vec::new();
        let mut slot = |rng: Xoshiro256pp| {
            streams.push(rng);
            streams.len() - 1
        };
        let axes = core::array::from_fn(|i| {
            let stream = |term| Xoshiro256pp::stream(seed, triad, i, term);
            if cfg.bias_run_to_run[i] > 0.0 {
                bias[i] += cfg.bias_run_to_run[i] * stream(Term::RunToRun).normal();
            }
            let lsb = match cfg.quantization {
                Quantization::Off => 0.0,
                Quantization::Increment(q) => q[i],
                Quantization::Rate(q) => q[i] * dt,
            };
            let white = (cfg.white_noise[i] > 0.0)
                .then(|| (cfg.white_noise[i] / libm::sqrt(dt), slot(stream(Term::White))));
            let gm = (cfg.bias_instability[i] > 0.0).then(|| {
                let mut rng = stream(Term::GaussMarkov);
                let gm =
                    GaussMarkov::new(cfg.bias_instability[i], cfg.bias_instability_tau_s[i], dt, &mut rng);
                (gm, slot(rng))
            });
            let rw = (cfg.rate_random_walk[i] > 0.0)
                .then(|| (RandomWalk::new(cfg.rate_random_walk[i], dt), slot(stream(Term::RateRandomWalk))));
            Axis {
                white,
                gm,
                rw,
                ramp: cfg.rate_ramp[i],
                quant: (lsb > 0.0).then(|| Quantizer {
                    residual: 0.0,
                    lsb,
                    inv_lsb: 1.0 / lsb,
                    out: lsb / dt,
                }),
                range: cfg.range[i],
            }
        });
        let sf = cfg.scale_factor.map(|s| 1.0 + s);
        let has_temp = cfg.bias_temp_poly != [[0.0; 3]; 3] || cfg.scale_factor_temp_poly != [[0.0; 3]; 3];
        TriadModel {
            a: cfg.misalignment,
            temp: TempPoly::new(&bias, &sf, &cfg.bias_temp_poly, &cfg.scale_factor_temp_poly),
            has_temp,
            last_temp: f64::NAN,
            terms: Terms { bias, diag: sf },
            bias_constant: bias,
            axes,
            streams: StreamBank::new(&streams),
            vib: cfg.vibration.iter().map(|v| Sinusoid::new(v, dt)).collect(),
        }
    }

    /// The terms at sensor temperature `t_c`.
    #[inline(always)]
    fn terms_at(&mut self, t_c: f64) -> Terms {
        if self.has_temp && t_c.to_bits() != self.last_temp.to_bits() {
            let v = self.temp.at(t_c - REFERENCE_TEMPERATURE_C);
            let terms = Terms { bias: [v[0], v[1], v[2]], diag: [v[3], v[4], v[5]] };
            self.terms = terms;
            self.last_temp = t_c;
            terms
        } else {
            self.terms
        }
    }

    /// Row i of (I + S + S_T + M) times `v`, the diagonal from `k`.
    #[inline(always)]
    fn row(&self, k: &Terms, i: usize, v: &[f64; 3]) -> f64 {
        let mut a = self.a[i];
        a[i] = k.diag[i];
        a[0] * v[0] + a[1] * v[1] + a[2] * v[2]
    }

    /// (I + S + S_T + M) times `v`, the diagonal from `k`.
    #[inline(always)]
    fn apply(&self, k: &Terms, v: &[f64; 3]) -> [f64; 3] {
        [self.row(k, 0, v), self.row(k, 1, v), self.row(k, 2, v)]
    }

    /// Adds biases, in-run noise and vibration to the deterministic part `v`, clips and
    /// quantizes, in place. Returns a bit per clipped axis. With `RECORD`, the terms it applied
    /// go to `rec` (`input` is the true value, for the systematic error); the arithmetic on `v`
    /// is the same either way.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn finish<const RECORD: bool>(
        &mut self,
        k: &Terms,
        v: &mut [f64; 3],
        t_ns: i64,
        t_mid: f64,
        dt: f64,
        z: &Ziggurat,
        input: &[f64; 3],
        rec: &mut TriadErrors,
    ) -> u32 {
        let mut vib = [0.0; 3];
        for s in &mut self.vib {
            s.advance(t_ns, t_mid);
            for ((v, c), sn) in vib.iter_mut().zip(&s.c).zip(&s.s) {
                *v += c * s.sin + sn * s.cos;
            }
        }
        let mut w = [0.0; BANK_LANES];
        if !self.streams.is_empty() {
            self.streams.normals(z, &mut w);
        }
        let mut clipped = 0u32;
        for (i, v) in v.iter_mut().enumerate() {
            let a = &mut self.axes[i];
            let mut x = *v + k.bias[i];
            let mut gm_i = 0.0;
            let mut rw_i = 0.0;
            if let Some((gm, j)) = &mut a.gm {
                gm_i = gm.step(w[*j]);
                x += gm_i;
            }
            if let Some((rw, j)) = &mut a.rw {
                rw_i = rw.step(w[*j]);
                x += rw_i;
            }
            let ramp_i = a.ramp * t_mid;
            x += ramp_i;
            if RECORD {
                rec.constant[i] = self.bias_constant[i];
                rec.temperature[i] = k.bias[i] - self.bias_constant[i];
                rec.gauss_markov[i] = gm_i;
                rec.random_walk[i] = rw_i;
                rec.ramp[i] = ramp_i;
                rec.bias[i] = k.bias[i] + gm_i + rw_i + ramp_i;
                rec.scale_factor[i] = k.diag[i] - 1.0;
                rec.error[i] = x - input[i];
            }
            if let Some((sigma, j)) = &a.white {
                x += *sigma * w[*j];
            }
            x += vib[i];
            if x.abs() > a.range {
                x = x.clamp(-a.range, a.range);
                clipped |= 1 << i;
            }
            if let Some(q) = &mut a.quant {
                x = q.step(x, dt);
            }
            *v = x;
        }
        clipped
    }
}

/// The error terms of one triad for one sample, as the model applied them (see
/// [`ImuErrorsSample`]).
#[derive(Debug, Clone, Copy, Default)]
struct TriadErrors {
    bias: [f64; 3],
    constant: [f64; 3],
    temperature: [f64; 3],
    gauss_markov: [f64; 3],
    random_walk: [f64; 3],
    ramp: [f64; 3],
    scale_factor: [f64; 3],
    error: [f64; 3],
}

/// Estimates the interval-average angular acceleration from the ideal gyro samples.
#[derive(Debug, Clone)]
struct OmegaDot {
    prev: [[f64; 3]; 2],
    n: u32,
    /// 1/Δt and ½/Δt.
    inv_dt: f64,
    half_inv_dt: f64,
}

impl OmegaDot {
    fn new(inv_dt: f64) -> Self {
        OmegaDot { prev: [[0.0; 3]; 2], n: 0, inv_dt, half_inv_dt: 0.5 * inv_dt }
    }

    #[inline]
    fn update(&mut self, w: &[f64; 3]) -> [f64; 3] {
        let [p1, p2] = self.prev;
        let inv_dt = self.inv_dt;
        let d = match self.n {
            0 => [0.0; 3],
            1 => [(w[0] - p1[0]) * inv_dt, (w[1] - p1[1]) * inv_dt, (w[2] - p1[2]) * inv_dt],
            _ => {
                let h = self.half_inv_dt;
                [
                    (3.0 * w[0] - 4.0 * p1[0] + p2[0]) * h,
                    (3.0 * w[1] - 4.0 * p1[1] + p2[1]) * h,
                    (3.0 * w[2] - 4.0 * p1[2] + p2[2]) * h,
                ]
            }
        };
        self.prev = [*w, p1];
        self.n = self.n.saturating_add(1);
        d
    }
}

/// Accelerometer positions: one point for all three (the usual case, computed once), or one each.
#[derive(Debug, Clone)]
enum Lever {
    Common([f64; 3]),
    PerSensor([[f64; 3]; 3]),
}

/// The lever-arm term: the positions, the ω̇ estimate it needs and its constant Δt²/12.
#[derive(Debug, Clone)]
struct LeverArm {
    r: Lever,
    wdot: OmegaDot,
    /// Δt²/12.
    k: f64,
}

/// The IMU error model (SPEC §4): ideal interval-average samples in, measured samples out.
/// Pure (no clocks, no I/O); reproducible from its seed.
#[derive(Debug, Clone)]
pub struct ImuErrorModel {
    dt: f64,
    profile: TemperatureProfile,
    gyro: TriadModel,
    accel: TriadModel,
    g_sens: Option<[[f64; 3]; 3]>,
    g2: Option<[f64; 3]>,
    lever: Option<LeverArm>,
    counts: SaturationCounts,
    /// Whether [`ImuErrorModel::step`] runs its AVX2 build.
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

fn check_config(c: &ImuConfig) -> Result<(), ModelError> {
    let bad = |what: &str| Err(ModelError::Config(what.to_owned()));
    for (name, t) in [("gyro", &c.gyro.triad), ("accel", &c.accel.triad)] {
        let nonneg = [t.bias_run_to_run, t.white_noise, t.bias_instability, t.rate_random_walk];
        if nonneg.iter().flatten().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return bad(&format!("{name}: noise σ and densities must be finite and ≥ 0"));
        }
        for i in 0..3 {
            if t.bias_instability[i] > 0.0
                && !(t.bias_instability_tau_s[i].is_finite() && t.bias_instability_tau_s[i] > 0.0)
            {
                return bad(&format!("{name}: a Gauss–Markov bias needs τ > 0"));
            }
            if t.range[i].is_nan() || t.range[i] <= 0.0 {
                return bad(&format!("{name}: the range must be > 0 (infinite for none)"));
            }
        }
        if let Quantization::Increment(q) | Quantization::Rate(q) = t.quantization
            && q.iter().any(|x| !(x.is_finite() && *x >= 0.0))
        {
            return bad(&format!("{name}: quantization steps must be finite and ≥ 0"));
        }
        let finite = [t.scale_factor, t.bias, t.rate_ramp];
        let finite_m = [t.misalignment, t.bias_temp_poly, t.scale_factor_temp_poly];
        if finite.iter().flatten().chain(finite_m.iter().flatten().flatten()).any(|x| !x.is_finite()) {
            return bad(&format!("{name}: every coefficient must be finite"));
        }
        if t.vibration.iter().any(|v| !(v.frequency_hz.is_finite() && v.frequency_hz > 0.0)) {
            return bad(&format!("{name}: vibration frequencies must be > 0"));
        }
    }
    Ok(())
}

impl ImuErrorModel {
    /// A model of `cfg` for samples at `sample_rate_hz`, its random streams derived from `seed`
    /// (see [`crate::rng`]). The run-to-run biases are drawn here.
    pub fn new(cfg: &ImuConfig, seed: u64, sample_rate_hz: f64) -> Result<Self, ModelError> {
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(ModelError::SampleRate(sample_rate_hz));
        }
        check_config(cfg)?;
        let dt = 1.0 / sample_rate_hz;
        let nz = |m: &[[f64; 3]; 3]| *m != [[0.0; 3]; 3];
        Ok(ImuErrorModel {
            dt,
            profile: cfg.temperature.clone(),
            gyro: TriadModel::new(&cfg.gyro.triad, Triad::Gyro, seed, dt),
            accel: TriadModel::new(&cfg.accel.triad, Triad::Accel, seed, dt),
            g_sens: nz(&cfg.gyro.g_sensitivity).then_some(cfg.gyro.g_sensitivity),
            g2: (cfg.gyro.g2_sensitivity != [0.0; 3]).then_some(cfg.gyro.g2_sensitivity),
            lever: nz(&cfg.accel.lever_arm_m).then(|| {
                let r = cfg.accel.lever_arm_m;
                LeverArm {
                    r: if r[0] == r[1] && r[1] == r[2] { Lever::Common(r[0]) } else { Lever::PerSensor(r) },
                    wdot: OmegaDot::new(sample_rate_hz),
                    k: dt * dt / 12.0,
                }
            }),
            counts: SaturationCounts::default(),
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2"),
        })
    }

    /// Saturation counts so far.
    pub fn saturation(&self) -> SaturationCounts {
        self.counts
    }

    /// The sensor temperature the profile gives for `ideal` (its own `temperature_c` for the
    /// `input` profile).
    #[inline]
    pub fn temperature_at(&self, ideal: &ImuSample) -> f64 {
        self.profile.at(ideal.header.time_s(), ideal.temperature_c)
    }

    /// Measures one ideal sample at sensor temperature `temperature_c`: the header is copied
    /// (with [`flags::SATURATED`] set if a value was clipped), `temperature_c` is the given one.
    ///
    /// On x86-64 CPUs with AVX2 the same code runs compiled for AVX2 (about 7 % faster,
    /// measured). The output is the same to the bit: the same operations in the same order,
    /// and Rust never contracts a multiply and an add into an FMA.
    #[inline]
    pub fn step(&mut self, ideal: &ImuSample, temperature_c: f64) -> ImuSample {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2 (see `new`).
            return unsafe { self.step_avx2(ideal, temperature_c) };
        }
        self.step_portable(ideal, temperature_c)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,popcnt,lzcnt")]
    fn step_avx2(&mut self, ideal: &ImuSample, temperature_c: f64) -> ImuSample {
        self.step_portable(ideal, temperature_c)
    }

    /// [`step`](Self::step) compiled for the baseline of the target, whatever the CPU has: the
    /// reference the AVX2 build is tested against.
    #[inline(always)]
    pub fn step_portable(&mut self, ideal: &ImuSample, temperature_c: f64) -> ImuSample {
        let (mut g, mut a) = (TriadErrors::default(), TriadErrors::default());
        self.step_impl::<false>(ideal, temperature_c, &mut g, &mut a)
    }

    /// [`step`](Self::step), and the error terms it applied (same `seq` and time as the
    /// measured sample, which is the same to the bit as [`step`](Self::step)'s).
    #[inline]
    pub fn step_with_errors(
        &mut self,
        ideal: &ImuSample,
        temperature_c: f64,
    ) -> (ImuSample, ImuErrorsSample) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU has AVX2 (see `new`).
            return unsafe { self.step_with_errors_avx2(ideal, temperature_c) };
        }
        self.step_with_errors_portable(ideal, temperature_c)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,popcnt,lzcnt")]
    fn step_with_errors_avx2(
        &mut self,
        ideal: &ImuSample,
        temperature_c: f64,
    ) -> (ImuSample, ImuErrorsSample) {
        self.step_with_errors_portable(ideal, temperature_c)
    }

    #[inline(always)]
    fn step_with_errors_portable(
        &mut self,
        ideal: &ImuSample,
        temperature_c: f64,
    ) -> (ImuSample, ImuErrorsSample) {
        let (mut g, mut a) = (TriadErrors::default(), TriadErrors::default());
        let out = self.step_impl::<true>(ideal, temperature_c, &mut g, &mut a);
        let errors = ImuErrorsSample {
            header: strapsim_protocol::SampleHeader { flags: 0, ..ideal.header },
            gyro_bias_rad_s: g.bias,
            gyro_bias_constant_rad_s: g.constant,
            gyro_bias_temperature_rad_s: g.temperature,
            gyro_bias_gauss_markov_rad_s: g.gauss_markov,
            gyro_bias_random_walk_rad_s: g.random_walk,
            gyro_bias_ramp_rad_s: g.ramp,
            gyro_scale_factor: g.scale_factor,
            gyro_error_rad_s: g.error,
            accel_bias_m_s2: a.bias,
            accel_bias_constant_m_s2: a.constant,
            accel_bias_temperature_m_s2: a.temperature,
            accel_bias_gauss_markov_m_s2: a.gauss_markov,
            accel_bias_random_walk_m_s2: a.random_walk,
            accel_bias_ramp_m_s2: a.ramp,
            accel_scale_factor: a.scale_factor,
            accel_error_m_s2: a.error,
            temperature_c,
        };
        (out, errors)
    }

    #[inline(always)]
    fn step_impl<const RECORD: bool>(
        &mut self,
        ideal: &ImuSample,
        temperature_c: f64,
        gyro_errors: &mut TriadErrors,
        accel_errors: &mut TriadErrors,
    ) -> ImuSample {
        let dt = self.dt;
        let t_ns = ideal.header.sim_time_ns;
        let t_mid = ideal.header.time_s() - 0.5 * dt;
        let w = &ideal.gyro_rad_s;
        let f = &ideal.accel_m_s2;
        let gk = self.gyro.terms_at(temperature_c);
        let ak = self.accel.terms_at(temperature_c);

        let mut g = self.gyro.apply(&gk, w);
        if let Some(gs) = &self.g_sens {
            for i in 0..3 {
                g[i] += gs[i][0] * f[0] + gs[i][1] * f[1] + gs[i][2] * f[2];
            }
        }
        if let Some(g2) = &self.g2 {
            g[0] += g2[0] * f[0] * f[2];
            g[1] += g2[1] * f[1] * f[2];
            g[2] += g2[2] * f[2] * f[1];
        }

        let mut a = match &mut self.lever {
            None => self.accel.apply(&ak, f),
            Some(lever) => {
                // f + L·r with L = [ω̇×] + [ω×]² + (Δt²/12)[ω̇×]², [v×]² = v vᵀ − |v|² I.
                let wd = lever.wdot.update(w);
                let k = lever.k;
                let d = w[0] * w[0]
                    + w[1] * w[1]
                    + w[2] * w[2]
                    + k * (wd[0] * wd[0] + wd[1] * wd[1] + wd[2] * wd[2]);
                let sym = |i: usize, j: usize| w[i] * w[j] + k * wd[i] * wd[j];
                let l = [
                    [sym(0, 0) - d, sym(0, 1) - wd[2], sym(0, 2) + wd[1]],
                    [sym(1, 0) + wd[2], sym(1, 1) - d, sym(1, 2) - wd[0]],
                    [sym(2, 0) - wd[1], sym(2, 1) + wd[0], sym(2, 2) - d],
                ];
                let at = |r: &[f64; 3]| {
                    [
                        f[0] + (l[0][0] * r[0] + l[0][1] * r[1] + l[0][2] * r[2]),
                        f[1] + (l[1][0] * r[0] + l[1][1] * r[1] + l[1][2] * r[2]),
                        f[2] + (l[2][0] * r[0] + l[2][1] * r[1] + l[2][2] * r[2]),
                    ]
                };
                match &lever.r {
                    Lever::Common(r) => self.accel.apply(&ak, &at(r)),
                    Lever::PerSensor(r) => [
                        self.accel.row(&ak, 0, &at(&r[0])),
                        self.accel.row(&ak, 1, &at(&r[1])),
                        self.accel.row(&ak, 2, &at(&r[2])),
                    ],
                }
            }
        };

        let z = Ziggurat::get();
        let gc = self.gyro.finish::<RECORD>(&gk, &mut g, t_ns, t_mid, dt, z, w, gyro_errors);
        let ac = self.accel.finish::<RECORD>(&ak, &mut a, t_ns, t_mid, dt, z, f, accel_errors);
        let mut header = ideal.header;
        self.counts.samples += 1;
        if gc | ac != 0 {
            header.flags |= flags::SATURATED;
            self.counts.saturated_samples += 1;
            for i in 0..3 {
                self.counts.gyro[i] += u64::from(gc >> i & 1);
                self.counts.accel[i] += u64::from(ac >> i & 1);
            }
        }
        ImuSample { header, gyro_rad_s: g, accel_m_s2: a, temperature_c }
    }

    /// [`step`](Self::step) at the temperature of the profile.
    #[inline]
    pub fn process(&mut self, ideal: &ImuSample) -> ImuSample {
        let t = self.temperature_at(ideal);
        self.step(ideal, t)
    }

    /// [`step_with_errors`](Self::step_with_errors) at the temperature of the profile.
    #[inline]
    pub fn process_with_errors(&mut self, ideal: &ImuSample) -> (ImuSample, ImuErrorsSample) {
        let t = self.temperature_at(ideal);
        self.step_with_errors(ideal, t)
    }
}

/// The `imu` stage (topic imu/ideal → imu/raw on port 0, imu/errors on port 1): per ideal
/// sample, the measured sample at the temperature of the profile and then the error terms the
/// model applied to it (same `seq` and time; the SATURATED flag only on the measured one).
/// Checks that samples arrive at the model's rate (within 1 ns), as the noise terms' discrete
/// forms assume.
///
/// With a [`Compensation`] ([`ImuStage::with_compensation`]) the measured sample is compensated
/// with a calibration before it is emitted (a calibrated sensor); the error terms stay those of
/// the sensor model.
#[derive(Debug, Clone)]
pub struct ImuStage {
    model: ImuErrorModel,
    period_ns: f64,
    last_ns: Option<i64>,
    compensation: Option<Compensation>,
}

impl ImuStage {
    pub fn new(cfg: &ImuConfig, seed: u64, sample_rate_hz: f64) -> Result<Self, ModelError> {
        let model = ImuErrorModel::new(cfg, seed, sample_rate_hz)?;
        Ok(ImuStage { period_ns: 1e9 / sample_rate_hz, model, last_ns: None, compensation: None })
    }

    /// The stage emitting compensated samples (see [`crate::calibration`]).
    pub fn with_compensation(mut self, compensation: Compensation) -> Self {
        self.compensation = Some(compensation);
        self
    }

    /// Saturation counts so far (for the run's report).
    pub fn saturation(&self) -> SaturationCounts {
        self.model.saturation()
    }
}

impl Stage for ImuStage {
    type In = ImuSample;
    type Out = Either<ImuSample, ImuErrorsSample>;

    fn step(&mut self, input: &ImuSample, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        let t = input.header.sim_time_ns;
        if let Some(last) = self.last_ns {
            let step = (t - last) as f64;
            if (step - self.period_ns).abs() > 1.0 {
                return Err(format!(
                    "imu: sample at t = {} s follows t = {} s: the step {} s is not the sample period {} s \
                     (the error model needs uniform sampling)",
                    strapsim_protocol::ns_to_s(t),
                    strapsim_protocol::ns_to_s(last),
                    step * 1e-9,
                    self.period_ns * 1e-9
                )
                .into());
            }
        }
        self.last_ns = Some(t);
        let (mut raw, errors) = self.model.process_with_errors(input);
        if let Some(c) = &mut self.compensation {
            raw = c
                .apply(&raw)
                .map_err(|e| format!("imu: sample at t = {} s: {e}", strapsim_protocol::ns_to_s(t)))?;
        }
        emit(Either::First(raw));
        emit(Either::Second(errors));
        Ok(())
    }
}
