//! strapsim-ekf: the loosely coupled GNSS/INS filter of SPEC §9, an error-state extended
//! Kalman filter closed around the strapsim-ins mechanization (reused, not forked: the filter
//! owns an [`strapsim_ins::Ins`], removes its bias estimates from every IMU sample before
//! [`strapsim_ins::Ins::step`], and feeds its error estimates back with
//! [`strapsim_ins::Ins::correct`]). Pure: no clocks, no I/O.
//!
//! - [`Ekf`]: predict (every IMU sample), covariance propagation, update (every fix), feedback.
//! - [`EkfStage`]: the `ekf` stage, imu + gnss → nav/aided + ekf/state, with the receiver's
//!   schedule as its merge promise.
//! - [`EkfConfig`] (the `[ekf]` table) and [`SensorModel::from_imu`], the mapping from the IMU
//!   config to the filter's noise model.
//!
//! # Error state (SPEC §9, Groves 2nd ed. ch. 14)
//!
//! `x = [δr_n (N, E, D, m), δv_n, ψ, δb_g, δb_a]` (15), plus the receiver's Gauss–Markov
//! position error `m` (3) when the receiver model has one (`gnss_error_states`). Every error is
//! estimate − truth; `Ĉ_nb = (I + [ψ×]) C_nb`; δb is the error of the bias-corrected sample
//! (measured − estimate − true). With `f_n = Ĉ_nb f_b`, `ω_in = ω_ie + ω_en`:
//!
//! ```text
//! δṙ = δv
//! δv̇ = −[f_n×] ψ + Ĉ_nb δb_a − [(2ω_ie + ω_en)×] δv + (2g/R) δr_D ê_D
//! ψ̇  = −[ω_in×] ψ − (∂ω_en/∂v) δv + Ĉ_nb δb_g
//! δḃ = −δb/τ + w   (τ = ∞: random walk),     ṁ = −m/τ_m + w_m
//! ```
//!
//! The transport-rate term of ψ̇ is the derivative of `ω_en = [v_E/(R_N+h), −v_N/(R_M+h),
//! −v_E tan φ/(R_N+h)]`; the gravity term is the vertical channel's instability (g falls by
//! 2g/R per metre up). Not modelled in F: the latitude dependence of ω_ie and of gravity, the
//! rotation of the local frame applied to δr.
//!
//! # Prediction and discretisation
//!
//! Every IMU sample: the bias estimates are removed, the INS steps, and the sample's attitude
//! `C_nb` and specific force `f_n` are integrated. Every `covariance_interval_s` (default
//! 0.1 s) and before every update, F is built from the interval's mean `C_nb` and `f_n` and the
//! current position and velocity, and, over the interval T,
//!
//! ```text
//! Φ = I + F T + (F T)²/2,      Q_d = ½ (Φ Q Φᵀ + Q) T,      P ← Φ P Φᵀ + Q_d
//! ```
//!
//! (products skip the zeros of Φ). The estimates of Gauss–Markov states decay with their
//! model between updates (`b̂ ← e^{−T/τ} b̂`, `m̂ ← e^{−T/τ_m} m̂`), as the closed-loop error
//! state's mean must stay zero. The per-sample cost is the INS step plus a dozen additions,
//! which is what lets the filter predict at the chain's IMU rate.
//!
//! # Process noise from the IMU config (the mapping)
//!
//! Per axis, from the `[imu]` table the run's IMU stage uses (SI, `strapsim_imu::TriadConfig`):
//!
//! | filter | from the IMU config |
//! |---|---|
//! | ψ white density (gyro) | `N_g²` (ARW²), rotated into n: `Ĉ diag(N²) Ĉᵀ` |
//! | δv white density (accel) | `N_a²` (VRW²), the same way |
//! | bias density q | `2σ_B²/τ_B` (bias instability, SPEC §4's Gauss–Markov) `+ K²` (rate random walk) |
//! | bias τ | `τ_B` if the triad's bias is Gauss–Markov alone (no K, constant part < 0.1 σ_B), else ∞ (random walk) |
//! | bias initial σ | `√(σ_c² + σ_B²)`, σ_c the constant part: fixed bias, run-to-run σ, temperature bias at the profile's extreme ΔT, and scale factor and misalignment at the steady input (Earth rate for the gyro, 1 g for the accelerometer) and g-sensitivity at 1 g, added in quadrature |
//!
//! The constant part is what a bias-only filter sees of those errors on a level, steady
//! vehicle: with the ADIS16465's ±0.05° accelerometer misalignment that is ~0.4 mg
//! (4·10⁻³ m/s²), a hundred times its 3.6 µg instability, so its accelerometer bias is a random
//! walk started at ~0.4 mg while its gyro bias stays a Gauss–Markov state of σ_B = 2 °/h,
//! τ = 100 s. The filter's bias estimates are therefore to be compared with the systematic
//! error of `imu/errors` (`gyro_error_rad_s`, `accel_error_m_s2`), which is the bias when
//! there is no scale factor, misalignment or g-sensitivity. Those errors also make the
//! bias-equivalent error follow the input (misalignment × a roll rate, × a change of specific
//! force), which a Gauss–Markov or random-walk state of the datasheet's σ_B cannot follow:
//! `[ekf] bias_noise_scale` multiplies the bias densities for that, `gyro_bias_noise_scale` and
//! `accel_bias_noise_scale` those of one triad (the `aided` scenario takes 5 and 10, the least
//! its 20-seed Monte Carlo finds consistent). `gyro_bias_sigma_deg_h` and `accel_bias_sigma_ug`
//! replace the initial σ. Quantization noise
//! is not in Q (it is far below the white noise of every preset but `chapter3`'s).
//!
//! Denoised IMU input (`imu/clean`) keeps the low-frequency noise density, the part that
//! integrates into attitude and velocity errors, so the same N applies.
//!
//! # Update
//!
//! At each fix (the antenna's position, and velocity when the fix has one), with the INS state
//! at the fix's valid time t_v (kept in a history of `max_latency_s`; the fix arrives at t_v +
//! latency):
//!
//! ```text
//! z_r = r̂_a(t_v) − r_fix   (NED m),   r̂_a = r̂ + Ĉ l_a
//! z_v = v̂ + Ĉ (ω̂_nb × l_a) − v_fix
//! H_r = [I, −L I, −[(Ĉ l_a)×], 0, 0, −I],   H_v = [0, I, −[(Ĉ (ω̂_nb × l_a))×], −Ĉ[l_a×], 0, 0]
//! ```
//!
//! (L = latency: `δr(t_v) ≈ δr(now) − δv L`; the receiver-error columns only with those
//! states). R is the fix's own 1σ squared, less the modelled Gauss–Markov variance when the
//! receiver error is a state (the rest is its white part), floored at (0.1 mm)². Then the
//! innovation `ν = z − H x̂⁻`, `S = H P Hᵀ + R` (Cholesky), `K = P Hᵀ S⁻¹`, and Joseph's form
//! `P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ`, computed so that it is symmetric by construction.
//!
//! # Closed loop
//!
//! `x̂ = K ν`: the INS is corrected (`r̂ −= δr`, `v̂ −= δv`, `Ĉ ← exp(−[ψ×]) Ĉ`), the bias
//! estimates take the bias errors (`b̂ += δb̂`, subtracted from every following IMU sample),
//! the states history (for the next delayed fix) is corrected alike, and those error states
//! are zero again; the receiver-error estimate stays in the state.
//!
//! # Initialisation
//!
//! From the true initial state of the scenario plus initial errors drawn under the seed from
//! the configured σ (position, velocity, tilt, heading), with P₀ their variances; biases start
//! at 0 with the mapping's σ. A static or unaccelerated vehicle makes heading and the
//! horizontal accelerometer biases weakly observable (only through the Earth rate and the tilt
//! they cause); manoeuvres (turns, accelerations) separate them.
//!
//! # Not modelled
//!
//! Scale-factor and misalignment states (their effect is in the bias states, see the mapping),
//! tightly coupled pseudo-ranges, outlier rejection, the latitude terms of F, clock errors of
//! the receiver, and time-varying lever arms.

pub mod config;
pub mod filter;
pub mod stage;

pub use config::{EkfConfig, EkfSpec, SensorModel, TriadModel};
pub use filter::{ATT, BA, BG, Ekf, EkfError, GNSS, Mat, N, POS, ReceiverModel, VEL};
pub use stage::EkfStage;
