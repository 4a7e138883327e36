//! Random streams of the error model: one portable generator per (seed, triad, axis, term), and
//! standard normal variates by a ziggurat.
//!
//! # Generator
//!
//! xoshiro256++ (Blackman & Vigna 2019, the reference `xoshiro256plusplus.c`): 256 bits of state,
//! period 2²⁵⁶ − 1, integer operations only, so every platform produces the same bits. Its
//! state is filled from a 64-bit stream key with SplitMix64 (the seeding the authors
//! recommend).
//!
//! # Stream keys
//!
//! `key = mix(mix(seed ⊕ DOMAIN) ⊕ (triad << 32 | axis << 16 | term))`, with `mix` the SplitMix64
//! output function applied to `x + 0x9e3779b97f4a7c15` (a bijection of u64). For a fixed seed,
//! distinct (triad, axis, term) give distinct keys, and each stream depends on nothing but its
//! own key: adding a term or an axis, or changing any other parameter, never changes another
//! term's variates. Each stochastic term draws from its stream only when it is enabled, and
//! always the same number of variates per sample.
//!
//! # Normal variates
//!
//! Marsaglia & Tsang's ziggurat (2000) with 256 layers, in the form of Doornik (2005): one u64
//! per attempt, its low 8 bits choose the layer and its top 52 bits (disjoint from them) give
//! the uniform, which avoids the correlation between layer and value of the original. The
//! tail beyond R uses Marsaglia's exponential method. About 99 % of the variates cost one
//! u64, a table look-up, a multiply and a compare. The tables are computed once from the
//! layer equations with the `libm` crate (pure Rust), so they, like every variate, are the same
//! on every platform.

use std::sync::OnceLock;

/// Golden-ratio increment of SplitMix64.
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;
/// Domain separator of strapsim's IMU streams ("IMUERRS1" in ASCII).
const DOMAIN: u64 = 0x494d_5545_5252_5331;

/// SplitMix64's output function of `x + GOLDEN` (Steele, Lea & Flood 2014): a bijection.
pub const fn mix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Which triad a stream belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Triad {
    Gyro = 1,
    Accel = 2,
}

/// Which stochastic term a stream drives. The numbers are part of the stream keys: never
/// renumber, only add.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Term {
    /// The run-to-run bias, drawn once.
    RunToRun = 1,
    /// White rate noise (ARW / VRW).
    White = 2,
    /// First-order Gauss–Markov bias instability.
    GaussMarkov = 3,
    /// Rate random walk.
    RateRandomWalk = 4,
}

/// The key of the stream of (`seed`, `triad`, `axis`, `term`), see the module docs.
pub fn stream_key(seed: u64, triad: Triad, axis: usize, term: Term) -> u64 {
    let tag = (triad as u64) << 32 | (axis as u64) << 16 | term as u64;
    mix64(mix64(seed ^ DOMAIN) ^ tag)
}

/// The xoshiro256++ generator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256pp {
    s: [u64; 4],
}

impl Xoshiro256pp {
    /// A generator with the given state (not all zero).
    pub fn from_state(s: [u64; 4]) -> Self {
        assert!(s != [0; 4], "xoshiro256++ state must not be all zero");
        Self { s }
    }

    /// A generator whose state is four successive SplitMix64 outputs from `key`.
    pub fn from_key(key: u64) -> Self {
        let mut x = key;
        let mut s = [0u64; 4];
        for w in &mut s {
            *w = mix64(x);
            x = x.wrapping_add(GOLDEN);
        }
        // SplitMix64 is a bijection over a full period: four successive outputs are never all
        // zero, but keep the invariant explicit.
        if s == [0; 4] {
            s[0] = GOLDEN;
        }
        Self { s }
    }

    /// The generator of stream (`seed`, `triad`, `axis`, `term`).
    pub fn stream(seed: u64, triad: Triad, axis: usize, term: Term) -> Self {
        Self::from_key(stream_key(seed, triad, axis, term))
    }

    #[inline(always)]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in the open interval (0, 1): `(k + ½)·2⁻⁵³` for a 53-bit k.
    #[inline]
    pub fn open01(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [0, 1): `k·2⁻⁵³`.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal variate (ziggurat, see the module docs).
    #[inline(always)]
    pub fn normal(&mut self) -> f64 {
        self.normal_with(Ziggurat::get())
    }

    /// [`normal`](Self::normal) with the tables at hand (hot loops fetch them once).
    #[inline(always)]
    pub fn normal_with(&mut self, z: &Ziggurat) -> f64 {
        let bits = self.next_u64();
        match z.try_fast(bits) {
            Ok(x) => x,
            Err((i, u, x)) => self.normal_rejected(z, i, u, x),
        }
    }

    /// Finishes a variate whose first attempt (layer i, uniform u, candidate x) missed the
    /// fast path: wedge or tail test, then further attempts, all from this stream.
    #[cold]
    #[inline(never)]
    fn normal_rejected(&mut self, z: &Ziggurat, mut i: usize, mut u: f64, mut x: f64) -> f64 {
        loop {
            if let Some(x) = self.normal_slow(z, i, u, x) {
                return x;
            }
            match z.try_fast(self.next_u64()) {
                Ok(x) => return x,
                Err(next) => (i, u, x) = next,
            }
        }
    }

    #[cold]
    #[inline(never)]
    fn normal_slow(&mut self, z: &Ziggurat, i: usize, u: f64, x: f64) -> Option<f64> {
        if i == 0 {
            // Tail |x| > R (Marsaglia 1964).
            loop {
                let a = libm::log(self.open01()) / ZIG_R;
                let b = libm::log(self.open01());
                if -2.0 * b >= a * a {
                    return Some(if u < 0.0 { a - ZIG_R } else { ZIG_R - a });
                }
            }
        }
        let uy = self.uniform();
        let y = z.f[i + 1] + (z.f[i] - z.f[i + 1]) * uy;
        let accept = z.wedge_bound(i, x.abs(), uy, y).unwrap_or_else(|| y < libm::exp(-0.5 * x * x));
        accept.then_some(x)
    }
}

/// Lanes of a [`StreamBank`].
pub const BANK_LANES: usize = 12;

/// Up to [`BANK_LANES`] xoshiro256++ streams stepped together, as a structure of arrays, so that
/// the compiler vectorizes the step across streams. Lane j produces exactly the sequence of the
/// [`Xoshiro256pp`] it was made from (integer operations give the same bits however they are
/// scheduled).
#[derive(Debug, Clone)]
pub struct StreamBank {
    s: [[u64; BANK_LANES]; 4],
    len: usize,
}

impl StreamBank {
    /// A bank of `streams` (at most [`BANK_LANES`]).
    pub fn new(streams: &[Xoshiro256pp]) -> Self {
        assert!(streams.len() <= BANK_LANES, "a stream bank holds at most {BANK_LANES} streams");
        // Unused lanes step too (a fixed trip count vectorizes best); any non-zero state will do.
        let mut bank = StreamBank { s: [[GOLDEN; BANK_LANES]; 4], len: streams.len() };
        for (j, g) in streams.iter().enumerate() {
            bank.set_lane(j, g);
        }
        bank
    }

    /// Whether the bank holds no streams.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The next u64 of every lane.
    #[inline(always)]
    fn next_all(&mut self, out: &mut [u64; BANK_LANES]) {
        let [s0, s1, s2, s3] = &mut self.s;
        for j in 0..BANK_LANES {
            out[j] = s0[j].wrapping_add(s3[j]).rotate_left(23).wrapping_add(s0[j]);
            let t = s1[j] << 17;
            s2[j] ^= s0[j];
            s3[j] ^= s1[j];
            s1[j] ^= s2[j];
            s0[j] ^= s3[j];
            s2[j] ^= t;
            s3[j] = s3[j].rotate_left(45);
        }
    }

    fn lane(&self, j: usize) -> Xoshiro256pp {
        Xoshiro256pp { s: [self.s[0][j], self.s[1][j], self.s[2][j], self.s[3][j]] }
    }

    fn set_lane(&mut self, j: usize, g: &Xoshiro256pp) {
        for (row, w) in self.s.iter_mut().zip(g.s) {
            row[j] = w;
        }
    }

    /// One standard normal variate from each stream, in `out[..len]`: the same variates as
    /// [`Xoshiro256pp::normal`] on each stream alone.
    #[inline]
    pub fn normals(&mut self, z: &Ziggurat, out: &mut [f64; BANK_LANES]) {
        let mut bits = [0u64; BANK_LANES];
        self.next_all(&mut bits);
        for j in 0..self.len {
            out[j] = match z.try_fast(bits[j]) {
                Ok(x) => x,
                Err((i, u, x)) => self.rejected(z, j, i, u, x),
            };
        }
    }

    #[cold]
    #[inline(never)]
    fn rejected(&mut self, z: &Ziggurat, j: usize, i: usize, u: f64, x: f64) -> f64 {
        let mut g = self.lane(j);
        let v = g.normal_rejected(z, i, u, x);
        self.set_lane(j, &g);
        v
    }
}

/// Right edge of the base layer of the 256-layer normal ziggurat (Marsaglia & Tsang 2000).
const ZIG_R: f64 = 3.654_152_885_361_009;
/// Area of each layer (and of the base layer with its tail), for f(x) = exp(−x²/2).
/// `V = R·f(R) + √(π/2)·erfc(R/√2)`.
const ZIG_V: f64 = 0.004_928_673_233_974_658;

/// The ziggurat tables: layer edges `x[0] = V/f(R) > x[1] = R > … > x[256] = 0` and
/// `f[i] = exp(−x[i]²/2)`.
#[derive(Debug)]
pub struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

static TABLES: OnceLock<Ziggurat> = OnceLock::new();

impl Ziggurat {
    /// The wedge test of layer i without the exponential, where a line decides it: for |x| in
    /// `[x[i+1], x[i])` and `y = f[i+1] + (f[i] − f[i+1])·uy`, whether y < f(x) (accept), or
    /// None. The density runs from the wedge's top-left corner `(x[i+1], f[i+1])` to its
    /// bottom-right one; where it is convex (x ≥ 1) it lies below that chord and above its
    /// tangent at `x[i+1]`, where it is concave (x ≤ 1) the other way round.
    #[inline]
    pub fn wedge_bound(&self, i: usize, ax: f64, uy: f64, y: f64) -> Option<bool> {
        let (x0, x1, f1) = (self.x[i + 1], self.x[i], self.f[i + 1]);
        // y is below the chord iff uy exceeds the fraction of the way from x0 to x1.
        let below_chord = uy > (ax - x0) / (x1 - x0);
        let tangent = f1 - x0 * f1 * (ax - x0);
        if x0 >= 1.0 {
            if !below_chord {
                return Some(false);
            }
            if y < tangent {
                return Some(true);
            }
        } else if x1 <= 1.0 {
            if below_chord {
                return Some(true);
            }
            if y >= tangent {
                return Some(false);
            }
        }
        None
    }

    /// One attempt from 64 random bits: the variate, or (layer, uniform, candidate) when it
    /// falls outside the layer's rectangle. The low 8 bits choose the layer; the top 52 bits are
    /// the mantissa of a double in [2, 4), minus 3: u = k·2⁻⁵¹ − 1 in [−1, 1), exactly, without
    /// an integer-to-float conversion.
    #[inline(always)]
    pub fn try_fast(&self, bits: u64) -> Result<f64, (usize, f64, f64)> {
        let i = (bits & 0xff) as usize;
        let u = f64::from_bits(0x4000_0000_0000_0000 | (bits >> 12)) - 3.0;
        let x = u * self.x[i];
        if x.abs() < self.x[i + 1] { Ok(x) } else { Err((i, u, x)) }
    }

    /// The tables (computed on first use).
    #[inline]
    pub fn get() -> &'static Ziggurat {
        match TABLES.get() {
            Some(z) => z,
            None => tables(),
        }
    }
}

#[cold]
fn tables() -> &'static Ziggurat {
    TABLES.get_or_init(|| {
        let pdf = |x: f64| libm::exp(-0.5 * x * x);
        let mut x = [0.0; 257];
        x[0] = ZIG_V / pdf(ZIG_R);
        x[1] = ZIG_R;
        for i in 1..255 {
            // Layer i spans [0, x[i]] × [f(x[i]), f(x[i+1])] with area V.
            x[i + 1] = libm::sqrt(-2.0 * libm::log(ZIG_V / x[i] + pdf(x[i])));
        }
        x[256] = 0.0;
        let mut f = [0.0; 257];
        for i in 0..257 {
            f[i] = pdf(x[i]);
        }
        Ziggurat { x, f }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        // First outputs of the reference xoshiro256plusplus.c from state {1, 2, 3, 4}; the first
        // two are checked by hand in the comment: rotl(1 + 4, 23) + 1 = 41943041, and after one
        // step s = {7, 0, 262146, 6·2⁴⁵}, rotl(7 + 6·2⁴⁵, 23) + 7 = 58720359.
        let mut r = Xoshiro256pp::from_state([1, 2, 3, 4]);
        let expected: [u64; 10] = [
            41943041,
            58720359,
            3588806011781223,
            3591011842654386,
            9228616714210784205,
            9973669472204895162,
            14011001112246962877,
            12406186145184390807,
            15849039046786891736,
            10450023813501588000,
        ];
        for e in expected {
            assert_eq!(r.next_u64(), e);
        }
    }

    #[test]
    fn splitmix_output_function_matches_the_reference() {
        // SplitMix64 seeded with 0: first output 0xe220a8397b1dcdaf (Vigna's splitmix64.c).
        assert_eq!(mix64(0), 0xe220_a839_7b1d_cdaf);
    }

    #[test]
    fn stream_keys_differ_for_every_triad_axis_and_term() {
        let mut keys = Vec::new();
        for seed in [0u64, 1, u64::MAX] {
            for triad in [Triad::Gyro, Triad::Accel] {
                for axis in 0..3 {
                    for term in [Term::RunToRun, Term::White, Term::GaussMarkov, Term::RateRandomWalk] {
                        keys.push(stream_key(seed, triad, axis, term));
                    }
                }
            }
        }
        let n = keys.len();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), n);
    }

    #[test]
    fn a_stream_bank_reproduces_each_stream_alone() {
        // 20000 variates per lane (≈ 1 % take the wedge or tail path, which steps that lane
        // alone).
        let streams: Vec<Xoshiro256pp> = (0..9).map(|k| Xoshiro256pp::from_key(100 + k)).collect();
        let mut alone = streams.clone();
        let mut bank = StreamBank::new(&streams);
        let z = Ziggurat::get();
        let mut out = [0.0; BANK_LANES];
        for _ in 0..20_000 {
            bank.normals(z, &mut out);
            for (j, g) in alone.iter_mut().enumerate() {
                assert_eq!(out[j].to_bits(), g.normal().to_bits(), "lane {j}");
            }
        }
    }

    #[test]
    fn wedge_bounds_agree_with_the_density() {
        // Every layer, 2000 points of its wedge each: where a line decides, it decides as the
        // exponential does (ties within rounding of the density excepted).
        let z = Ziggurat::get();
        let mut r = Xoshiro256pp::from_key(5);
        let mut decided = 0usize;
        for i in 1..256 {
            for _ in 0..2000 {
                let ax = z.x[i + 1] + (z.x[i] - z.x[i + 1]) * r.uniform();
                let uy = r.uniform();
                let y = z.f[i + 1] + (z.f[i] - z.f[i + 1]) * uy;
                let f = libm::exp(-0.5 * ax * ax);
                if let Some(accept) = z.wedge_bound(i, ax, uy, y) {
                    decided += 1;
                    assert!(accept == (y < f) || (y - f).abs() < 1e-15, "layer {i}: x {ax}, y {y}, f {f}");
                }
            }
        }
        assert!(decided > 255 * 2000 * 8 / 10, "the lines decide only {decided} points");
    }

    #[test]
    fn ziggurat_layers_close_at_zero_with_equal_areas() {
        let z = Ziggurat::get();
        // The recursion from R must land near 0 at the top layer: the top strip's area
        // x[255]·(1 − f(x[255])) equals V only if R and V are consistent.
        let top = z.x[255] * (1.0 - z.f[255]);
        assert!((top - ZIG_V).abs() < 1e-9 * ZIG_V, "top layer area {top} vs {ZIG_V}");
        for i in 0..256 {
            assert!(z.x[i] > z.x[i + 1], "edges must decrease at {i}");
        }
    }

    #[test]
    fn normal_variates_have_unit_variance_and_gaussian_tails() {
        // n = 2·10⁶ variates. Standard errors: mean 1/√n; variance √(2/n); fourth moment
        // (E z⁴ = 3) √(96/n); tail fraction P(|z| > 3) = 0.0026998, binomial √(p(1−p)/n).
        // k = 5 standard errors each.
        let n = 2_000_000usize;
        let mut r = Xoshiro256pp::from_key(7);
        let (mut s1, mut s2, mut s4, mut tail) = (0.0, 0.0, 0.0, 0usize);
        for _ in 0..n {
            let z = r.normal();
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
            tail += (z.abs() > 3.0) as usize;
        }
        let nf = n as f64;
        let k = 5.0;
        assert!((s1 / nf).abs() < k / nf.sqrt(), "mean {}", s1 / nf);
        assert!((s2 / nf - 1.0).abs() < k * (2.0 / nf).sqrt(), "variance {}", s2 / nf);
        assert!((s4 / nf - 3.0).abs() < k * (96.0 / nf).sqrt(), "fourth moment {}", s4 / nf);
        let p = 0.002_699_796_063_260_2;
        let frac = tail as f64 / nf;
        assert!((frac - p).abs() < k * (p * (1.0 - p) / nf).sqrt(), "P(|z|>3) = {frac}");
    }

    #[test]
    fn normal_cdf_matches_at_several_points() {
        // Empirical CDF at z = −2, −1, −0.5, 0, 0.5, 1, 2 (Φ from tables), binomial standard error
        // √(Φ(1−Φ)/n), k = 5. This exercises every layer, the wedges and the tail.
        let n = 1_000_000usize;
        let mut r = Xoshiro256pp::from_key(11);
        let pts = [
            (-2.0, 0.022_750_131_948_179_2),
            (-1.0, 0.158_655_253_931_457_05),
            (-0.5, 0.308_537_538_725_986_9),
            (0.0, 0.5),
            (0.5, 0.691_462_461_274_013_1),
            (1.0, 0.841_344_746_068_543),
            (2.0, 0.977_249_868_051_820_8),
        ];
        let mut below = [0usize; 7];
        for _ in 0..n {
            let z = r.normal();
            for (j, (x, _)) in pts.iter().enumerate() {
                below[j] += (z < *x) as usize;
            }
        }
        for (j, (x, p)) in pts.iter().enumerate() {
            let frac = below[j] as f64 / n as f64;
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!((frac - p).abs() < 5.0 * se, "P(z < {x}) = {frac}, expected {p}");
        }
    }
}
