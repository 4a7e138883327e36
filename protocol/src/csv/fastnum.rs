//! Exact decimal → f64 conversion for the cells the protocol writer produces (ryu's shortest
//! round-trip form: `-0.0018330848500828561`, `-9.805129374065986`, `1.2345e-7`, `25.0`), about
//! twice as fast as a general parser on them, and the same value to the last bit.
//!
//! Two paths. The common form `-?D.F` (one integer digit, 1 to 23 fraction digits, no
//! exponent: every |v| < 10 from 1e-5 on) is read as a fixed window of digits, zero-padded, and
//! rounded by Eisel–Lemire, with few data-dependent branches ([`common_form`]; with SSE4.1, in
//! [`parse_sse41`], the window starts at the first significant digit). Everything else goes to
//! the general path ([`parse_general`]): digits are read 8 at a time (SWAR), leading zeros of a
//! fraction are skipped before counting significant digits, and the decimal `w · 10^q` (at most
//! 19 significant digits, so `w` is an exact u64) is rounded to nearest-even by Clinger's fast
//! path (`w ≤ 2^53`, `|q| ≤ 22`: one exact IEEE division or multiplication) or else by the
//! Eisel–Lemire algorithm on a 128-bit power of five, exactly as fast-float / Rust's
//! `core::num::dec2flt` do. Anything outside that
//! form or range (blanks, `+`, `.5`, `1.`, NaN, infinities, more than 19 significant digits,
//! |q| beyond the table, and the rare products Eisel–Lemire cannot round safely) returns `None`,
//! and the caller uses a general parser: the fast path never decides a value the general parser
//! would decide differently, it only declines.
//!
//! Used by the protocol's [`CsvReader`](super::CsvReader) and by the Allan reader of
//! strapsim-analysis. Why not the `fast-float2` crate: it was the Allan reader's parser before
//! this module, and with it the 24 h benchmark (`tools/analysis/benches/allan_24h.sh`) took
//! 1.33–1.78 s against 1.05–1.16 s with this one, alternating runs on the same machine. The tests
//! below hold this module to the standard library's bits on more than 2 M inputs.

/// Range of decimal exponents `q` covered by [`POW5`] (values from about 1e-64 to 1e50).
const Q_MIN: i32 = -64;
const Q_MAX: i32 = 32;

/// `5^q` for `q` in `Q_MIN ..= Q_MAX`, normalised to 128 bits (top bit set), as (high, low)
/// 64-bit words: the rows of fast-float's `POWER_OF_FIVE_128` (MIT / Apache-2.0, generated
/// there with big integers and tested against them) for this range.
#[allow(clippy::unreadable_literal)]
static POW5: [(u64, u64); (Q_MAX - Q_MIN + 1) as usize] = [
    (0xa87fea27a539e9a5, 0x3f2398d747b36224), // 5^-64
    (0xd29fe4b18e88640e, 0x8eec7f0d19a03aad), // 5^-63
    (0x83a3eeeef9153e89, 0x1953cf68300424ac), // 5^-62
    (0xa48ceaaab75a8e2b, 0x5fa8c3423c052dd7), // 5^-61
    (0xcdb02555653131b6, 0x3792f412cb06794d), // 5^-60
    (0x808e17555f3ebf11, 0xe2bbd88bbee40bd0), // 5^-59
    (0xa0b19d2ab70e6ed6, 0x5b6aceaeae9d0ec4), // 5^-58
    (0xc8de047564d20a8b, 0xf245825a5a445275), // 5^-57
    (0xfb158592be068d2e, 0xeed6e2f0f0d56712), // 5^-56
    (0x9ced737bb6c4183d, 0x55464dd69685606b), // 5^-55
    (0xc428d05aa4751e4c, 0xaa97e14c3c26b886), // 5^-54
    (0xf53304714d9265df, 0xd53dd99f4b3066a8), // 5^-53
    (0x993fe2c6d07b7fab, 0xe546a8038efe4029), // 5^-52
    (0xbf8fdb78849a5f96, 0xde98520472bdd033), // 5^-51
    (0xef73d256a5c0f77c, 0x963e66858f6d4440), // 5^-50
    (0x95a8637627989aad, 0xdde7001379a44aa8), // 5^-49
    (0xbb127c53b17ec159, 0x5560c018580d5d52), // 5^-48
    (0xe9d71b689dde71af, 0xaab8f01e6e10b4a6), // 5^-47
    (0x9226712162ab070d, 0xcab3961304ca70e8), // 5^-46
    (0xb6b00d69bb55c8d1, 0x3d607b97c5fd0d22), // 5^-45
    (0xe45c10c42a2b3b05, 0x8cb89a7db77c506a), // 5^-44
    (0x8eb98a7a9a5b04e3, 0x77f3608e92adb242), // 5^-43
    (0xb267ed1940f1c61c, 0x55f038b237591ed3), // 5^-42
    (0xdf01e85f912e37a3, 0x6b6c46dec52f6688), // 5^-41
    (0x8b61313bbabce2c6, 0x2323ac4b3b3da015), // 5^-40
    (0xae397d8aa96c1b77, 0xabec975e0a0d081a), // 5^-39
    (0xd9c7dced53c72255, 0x96e7bd358c904a21), // 5^-38
    (0x881cea14545c7575, 0x7e50d64177da2e54), // 5^-37
    (0xaa242499697392d2, 0xdde50bd1d5d0b9e9), // 5^-36
    (0xd4ad2dbfc3d07787, 0x955e4ec64b44e864), // 5^-35
    (0x84ec3c97da624ab4, 0xbd5af13bef0b113e), // 5^-34
    (0xa6274bbdd0fadd61, 0xecb1ad8aeacdd58e), // 5^-33
    (0xcfb11ead453994ba, 0x67de18eda5814af2), // 5^-32
    (0x81ceb32c4b43fcf4, 0x80eacf948770ced7), // 5^-31
    (0xa2425ff75e14fc31, 0xa1258379a94d028d), // 5^-30
    (0xcad2f7f5359a3b3e, 0x96ee45813a04330),  // 5^-29
    (0xfd87b5f28300ca0d, 0x8bca9d6e188853fc), // 5^-28
    (0x9e74d1b791e07e48, 0x775ea264cf55347e), // 5^-27
    (0xc612062576589dda, 0x95364afe032a819e), // 5^-26
    (0xf79687aed3eec551, 0x3a83ddbd83f52205), // 5^-25
    (0x9abe14cd44753b52, 0xc4926a9672793543), // 5^-24
    (0xc16d9a0095928a27, 0x75b7053c0f178294), // 5^-23
    (0xf1c90080baf72cb1, 0x5324c68b12dd6339), // 5^-22
    (0x971da05074da7bee, 0xd3f6fc16ebca5e04), // 5^-21
    (0xbce5086492111aea, 0x88f4bb1ca6bcf585), // 5^-20
    (0xec1e4a7db69561a5, 0x2b31e9e3d06c32e6), // 5^-19
    (0x9392ee8e921d5d07, 0x3aff322e62439fd0), // 5^-18
    (0xb877aa3236a4b449, 0x9befeb9fad487c3),  // 5^-17
    (0xe69594bec44de15b, 0x4c2ebe687989a9b4), // 5^-16
    (0x901d7cf73ab0acd9, 0xf9d37014bf60a11),  // 5^-15
    (0xb424dc35095cd80f, 0x538484c19ef38c95), // 5^-14
    (0xe12e13424bb40e13, 0x2865a5f206b06fba), // 5^-13
    (0x8cbccc096f5088cb, 0xf93f87b7442e45d4), // 5^-12
    (0xafebff0bcb24aafe, 0xf78f69a51539d749), // 5^-11
    (0xdbe6fecebdedd5be, 0xb573440e5a884d1c), // 5^-10
    (0x89705f4136b4a597, 0x31680a88f8953031), // 5^-9
    (0xabcc77118461cefc, 0xfdc20d2b36ba7c3e), // 5^-8
    (0xd6bf94d5e57a42bc, 0x3d32907604691b4d), // 5^-7
    (0x8637bd05af6c69b5, 0xa63f9a49c2c1b110), // 5^-6
    (0xa7c5ac471b478423, 0xfcf80dc33721d54),  // 5^-5
    (0xd1b71758e219652b, 0xd3c36113404ea4a9), // 5^-4
    (0x83126e978d4fdf3b, 0x645a1cac083126ea), // 5^-3
    (0xa3d70a3d70a3d70a, 0x3d70a3d70a3d70a4), // 5^-2
    (0xcccccccccccccccc, 0xcccccccccccccccd), // 5^-1
    (0x8000000000000000, 0x0),                // 5^0
    (0xa000000000000000, 0x0),                // 5^1
    (0xc800000000000000, 0x0),                // 5^2
    (0xfa00000000000000, 0x0),                // 5^3
    (0x9c40000000000000, 0x0),                // 5^4
    (0xc350000000000000, 0x0),                // 5^5
    (0xf424000000000000, 0x0),                // 5^6
    (0x9896800000000000, 0x0),                // 5^7
    (0xbebc200000000000, 0x0),                // 5^8
    (0xee6b280000000000, 0x0),                // 5^9
    (0x9502f90000000000, 0x0),                // 5^10
    (0xba43b74000000000, 0x0),                // 5^11
    (0xe8d4a51000000000, 0x0),                // 5^12
    (0x9184e72a00000000, 0x0),                // 5^13
    (0xb5e620f480000000, 0x0),                // 5^14
    (0xe35fa931a0000000, 0x0),                // 5^15
    (0x8e1bc9bf04000000, 0x0),                // 5^16
    (0xb1a2bc2ec5000000, 0x0),                // 5^17
    (0xde0b6b3a76400000, 0x0),                // 5^18
    (0x8ac7230489e80000, 0x0),                // 5^19
    (0xad78ebc5ac620000, 0x0),                // 5^20
    (0xd8d726b7177a8000, 0x0),                // 5^21
    (0x878678326eac9000, 0x0),                // 5^22
    (0xa968163f0a57b400, 0x0),                // 5^23
    (0xd3c21bcecceda100, 0x0),                // 5^24
    (0x84595161401484a0, 0x0),                // 5^25
    (0xa56fa5b99019a5c8, 0x0),                // 5^26
    (0xcecb8f27f4200f3a, 0x0),                // 5^27
    (0x813f3978f8940984, 0x4000000000000000), // 5^28
    (0xa18f07d736b90be5, 0x5000000000000000), // 5^29
    (0xc9f2c9cd04674ede, 0xa400000000000000), // 5^30
    (0xfc6f7c4045812296, 0x4d00000000000000), // 5^31
    (0x9dc5ada82b70b59d, 0xf020000000000000), // 5^32
];

/// Exact powers of ten representable in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18,
    1e19, 1e20, 1e21, 1e22,
];

/// Whether the 8 bytes (little endian) are all ASCII digits.
#[inline(always)]
fn is_8digits(v: u64) -> bool {
    let a = v.wrapping_add(0x4646_4646_4646_4646);
    let b = v.wrapping_sub(0x3030_3030_3030_3030);
    (a | b) & 0x8080_8080_8080_8080 == 0
}

/// The value of 8 ASCII digits (little endian: the first digit in the low byte).
#[inline(always)]
fn parse_8digits(mut v: u64) -> u64 {
    const MASK: u64 = 0x0000_00FF_0000_00FF;
    const MUL1: u64 = 0x000F_4240_0000_0064;
    const MUL2: u64 = 0x0000_2710_0000_0001;
    v -= 0x3030_3030_3030_3030;
    v = (v * 10) + (v >> 8);
    let v1 = (v & MASK).wrapping_mul(MUL1);
    let v2 = ((v >> 16) & MASK).wrapping_mul(MUL2);
    u64::from((v1.wrapping_add(v2) >> 32) as u32)
}

/// Parses the number at the start of `s`: `-?D+(.D+)?([eE][-+]?D+)?` with at most 19
/// significant digits. Returns the correctly rounded value and the number of bytes it spans, or
/// `None` where the general parser has to decide (see the module docs). What follows the
/// number is the caller's to check.
#[inline(always)]
pub fn parse(s: &[u8]) -> Option<(f64, usize)> {
    parse_impl::<false>(s)
}

/// [`parse`] with the common form's digits converted by SSSE3 and SSE4.1 instructions instead of
/// 64-bit arithmetic, from its first significant digit (the same value; it leaves a few more
/// forms to the general path, see `common_fraction_sse41`).
///
/// # Safety
/// The CPU must support SSSE3 and SSE4.1, and the caller should itself be compiled with them
/// enabled (`#[target_feature(enable = "ssse3,sse4.1")]`), which lets the conversion inline.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub unsafe fn parse_sse41(s: &[u8]) -> Option<(f64, usize)> {
    parse_impl::<true>(s)
}

const ZEROS: u64 = 0x3030_3030_3030_3030;
/// `10^k` for `k` in 0..=8.
const POW10_U64: [u64; 9] = [1, 10, 100, 1000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

/// The high bit of every byte of `v` that is not an ASCII digit.
#[inline(always)]
fn non_digits(v: u64) -> u64 {
    (v.wrapping_add(0x4646_4646_4646_4646) | v.wrapping_sub(ZEROS)) & 0x8080_8080_8080_8080
}

/// `v` (8 bytes, little endian) with every byte from the `k`-th on (`k` in 0..=8) replaced by `0`.
#[inline(always)]
fn keep_digits(v: u64, k: usize) -> u64 {
    let keep = if k >= 8 { u64::MAX } else { (1u64 << (8 * k)) - 1 };
    (v & keep) | (ZEROS & !keep)
}

/// The value of the first `k` (0..=8) digits of `v` (8 bytes, little endian): shifted to the
/// top, `0` bytes shifted in below them.
#[inline(always)]
fn first_digits(v: u64, k: usize) -> u64 {
    let shift = (64 - 8 * k as u32) & 63; // k = 0 and k = 8: none
    let keep = if k == 0 { 0 } else { u64::MAX >> shift };
    let fill = if k >= 8 { 0 } else { ZEROS >> (8 * k as u32) };
    parse_8digits(((v & keep) << shift) | fill)
}

/// The run of ASCII digits at the start of `s[..8]` (`s.len() ≥ 8`): its value and its length
/// (0 to 8), from one 8-byte load.
#[inline(always)]
pub fn digit_run8(s: &[u8]) -> (u64, usize) {
    let v = u64::from_le_bytes(s[..8].try_into().expect("8 bytes"));
    let k = (non_digits(v).trailing_zeros() / 8) as usize;
    (first_digits(v, k), k)
}

/// [`common_form`], else [`parse_general`].
#[inline(always)]
fn parse_impl<const SSE41: bool>(s: &[u8]) -> Option<(f64, usize)> {
    common_form::<SSE41>(s).or_else(|| parse_general(s))
}

/// The common form, with few data-dependent branches: `-?D.F` with one integer digit and
/// 1 to 23 fraction digits (ryu's layout of every |v| < 10 from 1e-5 on), not followed by an
/// exponent. The digits are read as a fixed window, `w = D F₁…F₁₆` with the fraction
/// zero-padded to 16 digits (plus its 17th to 23rd digits, if any), and `w · 10^q` rounded by
/// Eisel–Lemire, which is exact for every `w` below 2^64 and these `q` (−16 to −23): the padding
/// changes `w` and `q`, not the decimal, so the value is the one the general path gives. The
/// fraction's digits are found from three 8-byte loads. `None` for anything else (left to
/// [`parse_general`]). With `SSE41`, the caller must be compiled with SSSE3 and SSE4.1 on a CPU
/// that has them ([`parse_sse41`]).
#[inline(always)]
fn common_form<const SSE41: bool>(s: &[u8]) -> Option<(f64, usize)> {
    let neg = s.first() == Some(&b'-');
    let i = usize::from(neg);
    // The sign, the integer digit, the point and three 8-byte chunks of fraction.
    if s.len() < i + 27 || s[i].wrapping_sub(b'0') > 9 || s[i + 1] != b'.' {
        return None;
    }
    let d0 = u64::from(s[i] - b'0');
    let f = i + 2;
    #[cfg(target_arch = "x86_64")]
    if SSE41 {
        // SAFETY: `parse_sse41`'s caller guarantees the features; `s.len() ≥ i + 27 = f + 25`
        // (checked above), as `common_fraction_sse41` needs.
        return unsafe { common_fraction_sse41(s, f, d0, neg) };
    }
    let chunk = |k: usize| u64::from_le_bytes(s[f + 8 * k..f + 8 * k + 8].try_into().expect("8 bytes"));
    let (c1, c2, c3) = (chunk(0), chunk(1), chunk(2));
    // The number of fraction digits: up to the first byte that is not one.
    let first16 = u128::from(non_digits(c1)) | u128::from(non_digits(c2)) << 64;
    let n = if first16 != 0 {
        (first16.trailing_zeros() / 8) as usize
    } else {
        16 + (non_digits(c3).trailing_zeros() / 8) as usize
    };
    let end = f + n;
    if n == 0 || n == 24 || matches!(s[end], b'e' | b'E') {
        return None;
    }
    // Significant digits, at most 19 so that `w` below is exact. The leading zeros of `0.0…`
    // are counted in the first chunk only: past 8 of them, `sig` counts some zeros as
    // significant, which only declines numbers the general path then decides.
    let zeros = ((c1 ^ ZEROS).trailing_zeros() / 8) as usize;
    let sig = if d0 == 0 { n - zeros.min(n) } else { n + 1 };
    if sig > 19 {
        return None;
    }
    let frac16 = sixteen_digits_swar(c1, c2, n);
    Some((fraction_value(d0, frac16, c3, n, neg), end))
}

/// The value of the common form from its integer digit `d0`, the first 16 fraction digits
/// zero-padded (`frac16`), the next 8 bytes `c3` and the number `n` (1 to 23) of fraction digits.
#[inline(always)]
fn fraction_value(d0: u64, frac16: u64, c3: u64, n: usize, neg: bool) -> f64 {
    // The 17th to 23rd fraction digits, if any, then the integer digit in front of all of them.
    let extra = n.saturating_sub(16);
    let tail = first_digits(c3, extra);
    let w = (d0 * 10_000_000_000_000_000 + frac16) * POW10_U64[extra] + tail;
    signed_fraction(w, -16 - extra as i32, neg)
}

/// `±w · 10^q` of the common form (`q` in −25..=−16), a zero `w` included.
#[inline(always)]
fn signed_fraction(w: u64, q: i32, neg: bool) -> f64 {
    let v = if w == 0 { 0.0 } else { eisel_lemire_fraction(q, w) };
    f64::from_bits(v.to_bits() | u64::from(neg) << 63)
}

/// [`common_form`] past the point, by SSSE3 and SSE4.1, with the digit window placed on the
/// significant digits: the fraction's first 16 bytes are classified in one vector (digit, `0`),
/// which gives its length `n` and, for `0.…`, its leading zeros `z` (at most 8 are counted);
/// then the 16 bytes from the first significant digit are converted, zero-padded: `w` holds
/// every significant digit (ryu writes at most 17: the 17th is added to `w` on its own) and
/// `w · 10^q` with `q` from −16 to −24 is rounded by Eisel–Lemire, exact there. Declines what
/// the portable path declines and more (more than 17 significant digits, or 17 with an integer
/// digit other than 0), which the general path then decides. `f` is where the fraction starts;
/// `s.len() ≥ f + 25`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn common_fraction_sse41(s: &[u8], f: usize, d0: u64, neg: bool) -> Option<(f64, usize)> {
    // SAFETY: the caller guarantees SSSE3 and SSE4.1 and 25 readable bytes at `f`; the unaligned
    // loads read 16 bytes at `f` and at `f + z` (`z ≤ 8`).
    unsafe {
        use std::arch::x86_64::*;
        debug_assert!(s.len() >= f + 25);
        let ascii0 = _mm_set1_epi8(b'0' as i8);
        let nine = _mm_set1_epi8(9);
        let d = _mm_sub_epi8(_mm_loadu_si128(s.as_ptr().add(f).cast::<__m128i>()), ascii0);
        // A byte is a digit iff its value less '0' is at most 9 (unsigned).
        let digit = _mm_movemask_epi8(_mm_cmpeq_epi8(_mm_max_epu8(d, nine), nine)) as u32;
        let zero = _mm_movemask_epi8(_mm_cmpeq_epi8(d, _mm_setzero_si128())) as u32;
        let non16 = !digit & 0xffff;
        let n = if non16 != 0 {
            non16.trailing_zeros() as usize
        } else {
            let c3 = u64::from_le_bytes(s[f + 16..f + 24].try_into().expect("8 bytes"));
            16 + (non_digits(c3).trailing_zeros() / 8) as usize
        };
        let end = f + n;
        if n == 0 || n == 24 || matches!(s[end], b'e' | b'E') {
            return None;
        }
        // Leading zeros of `0.…` (in the first 8 bytes; past them, zeros count as significant,
        // which only declines numbers), then the significant digits from the window's start.
        let z = if d0 == 0 { ((!zero | 0x100).trailing_zeros() as usize).min(n) } else { 0 };
        let sig = n - z;
        if sig > 17 || (d0 != 0 && sig > 16) {
            return None;
        }
        let dz = _mm_sub_epi8(_mm_loadu_si128(s.as_ptr().add(f + z).cast::<__m128i>()), ascii0);
        let lane = _mm_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let keep = _mm_cmpgt_epi8(_mm_set1_epi8(sig.min(16) as i8), lane);
        let t = _mm_maddubs_epi16(
            _mm_and_si128(dz, keep),
            _mm_setr_epi8(10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1, 10, 1),
        );
        let t = _mm_madd_epi16(t, _mm_setr_epi16(100, 1, 100, 1, 100, 1, 100, 1));
        let t = _mm_packus_epi32(t, t);
        let t = _mm_madd_epi16(t, _mm_setr_epi16(10000, 1, 10000, 1, 10000, 1, 10000, 1));
        let v = _mm_cvtsi128_si64(t) as u64;
        let w16 = (v & 0xffff_ffff) * 100_000_000 + (v >> 32);
        // The 17th significant digit, if there is one (a digit then: it is inside the fraction).
        // Arithmetic rather than a choice: 16 and 17 digits come in about equal numbers, in no
        // order a branch predictor could learn.
        let long = u64::from(sig > 16);
        let d17 = u64::from((*s.get_unchecked(f + z + 16)).wrapping_sub(b'0'));
        let w = w16 * (1 + 9 * long) + (d17 & long.wrapping_neg()) + d0 * 10_000_000_000_000_000;
        Some((signed_fraction(w, -16 - z as i32 - long as i32, neg), end))
    }
}

/// The value of the first `n` (1 to 16, more counts as 16) digits of the 16 bytes `c1`, `c2`
/// (little endian), followed by zeros to 16 digits.
#[inline(always)]
fn sixteen_digits_swar(c1: u64, c2: u64, n: usize) -> u64 {
    parse_8digits(keep_digits(c1, n)) * 100_000_000 + parse_8digits(keep_digits(c2, n.saturating_sub(8)))
}

/// The general fast path: any `-?D+(.D+)?([eE][-+]?D+)?` of at most 19 significant digits, digits
/// read 8 at a time, rounded by Clinger's fast path or Eisel–Lemire.
#[inline]
fn parse_general(s: &[u8]) -> Option<(f64, usize)> {
    let neg = s.first() == Some(&b'-');
    let mut i = usize::from(neg);
    let int_start = i;
    // Integer part; a single digit is the common case.
    let mut w = u64::from(s.get(i)?.wrapping_sub(b'0'));
    if w > 9 {
        return None;
    }
    i += 1;
    while let Some(&c) = s.get(i) {
        let d = c.wrapping_sub(b'0');
        if d > 9 || i - int_start == 19 {
            break;
        }
        w = w * 10 + u64::from(d);
        i += 1;
    }
    let int_digits = i - int_start;
    if s.get(i).is_some_and(u8::is_ascii_digit) {
        return None;
    }
    // Significant digits so far; leading zeros of the integer part are counted (conservative).
    let mut sig = if w == 0 { 0 } else { int_digits };
    let mut q: i32 = 0;
    if s.get(i) == Some(&b'.') {
        i += 1;
        let frac_start = i;
        if w == 0 {
            // Leading zeros of the fraction, 8 at a time (their number varies from value to
            // value, which a byte loop would mispredict).
            if let Some(chunk) = s.get(i..i + 8) {
                let v = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
                i += ((v ^ 0x3030_3030_3030_3030).trailing_zeros() / 8) as usize;
            }
            while s.get(i) == Some(&b'0') {
                i += 1;
            }
        }
        while sig + 8 <= 19 {
            let Some(chunk) = s.get(i..i + 8) else { break };
            let v = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
            if !is_8digits(v) {
                break;
            }
            w = w * 100_000_000 + parse_8digits(v);
            i += 8;
            sig += 8;
        }
        while let Some(&c) = s.get(i) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            if sig == 19 {
                return None;
            }
            w = w * 10 + u64::from(d);
            i += 1;
            sig += 1;
        }
        let frac_digits = i - frac_start;
        if frac_digits == 0 {
            return None;
        }
        q = -(frac_digits as i32);
    }
    if let Some(b'e' | b'E') = s.get(i) {
        let mut j = i + 1;
        let exp_neg = match s.get(j) {
            Some(b'-') => {
                j += 1;
                true
            }
            Some(b'+') => {
                j += 1;
                false
            }
            _ => false,
        };
        let exp_start = j;
        let mut e: i32 = 0;
        while let Some(&c) = s.get(j) {
            let d = c.wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            if j - exp_start == 4 {
                return None;
            }
            e = e * 10 + i32::from(d);
            j += 1;
        }
        if j == exp_start {
            return None;
        }
        q += if exp_neg { -e } else { e };
        i = j;
    }
    let v = if w == 0 {
        0.0
    } else if w <= 1 << 53 && (-22..=22).contains(&q) {
        // Clinger: both operands exact, so the one rounding is the correct one.
        let f = w as f64;
        if q < 0 { f / POW10[(-q) as usize] } else { f * POW10[q as usize] }
    } else {
        eisel_lemire(q, w)?
    };
    Some((if neg { -v } else { v }, i))
}

/// [`eisel_lemire`] for the common form's exponents, `q` in −25..=−16 (and `w > 0`), where it
/// always decides: the 128-bit product is exact enough for every `q` in −27..=55, the result is
/// normal (about 1e-23 at least) and no product of these `q` is halfway between two floats
/// (that needs −4 ≤ q ≤ 23). The same operations as there, without those checks.
#[inline(always)]
fn eisel_lemire_fraction(q: i32, w: u64) -> f64 {
    debug_assert!((-25..=-16).contains(&q) && w > 0);
    let (hi, _, lz) = product(q, w);
    let upperbit = (hi >> 63) as i32;
    let mantissa = hi >> (upperbit + 64 - MANTISSA_BITS - 3);
    let power2 = binary_exponent(q) + upperbit - lz as i32 + 1023;
    let (mantissa, power2) = round_mantissa(mantissa, power2);
    f64::from_bits(mantissa | (power2 as u64) << MANTISSA_BITS)
}

/// Explicit mantissa bits of an f64.
const MANTISSA_BITS: i32 = 52;

/// Eisel–Lemire's product `w · 5^q` of the normalised `w` to 55 significant bits (the high
/// word's precision, plus the low word's contribution only where the high word's low bits are
/// all ones): its high and low words, and the leading zeros taken off `w`.
#[inline(always)]
fn product(q: i32, w: u64) -> (u64, u64, u32) {
    let lz = w.leading_zeros();
    let w = w << lz;
    let (p_hi, p_lo) = POW5[(q - Q_MIN) as usize];
    let mask = u64::MAX >> (MANTISSA_BITS + 3);
    let first = u128::from(w) * u128::from(p_hi);
    let (mut lo, mut hi) = (first as u64, (first >> 64) as u64);
    if hi & mask == mask {
        let second_hi = ((u128::from(w) * u128::from(p_lo)) >> 64) as u64;
        lo = lo.wrapping_add(second_hi);
        if second_hi > lo {
            hi += 1;
        }
    }
    (hi, lo, lz)
}

/// floor(q · log2(10)) + 63 via the 16.16 fixed-point constant.
#[inline(always)]
fn binary_exponent(q: i32) -> i32 {
    (q.wrapping_mul(152_170 + 65536) >> 16) + 63
}

/// The 54-bit `mantissa` rounded (its last bit decides) to the 53 bits of an f64 with the
/// biased exponent `power2` (one more where the rounding carries out), without the implicit bit.
#[inline(always)]
fn round_mantissa(mut mantissa: u64, mut power2: i32) -> (u64, i32) {
    mantissa += mantissa & 1;
    mantissa >>= 1;
    if mantissa >= 2 << MANTISSA_BITS {
        mantissa = 1 << MANTISSA_BITS;
        power2 += 1;
    }
    (mantissa & !(1 << MANTISSA_BITS), power2)
}

/// `w · 10^q` (w > 0) rounded to nearest-even, or `None` if the 128-bit product cannot decide
/// it or `q` is outside the table. A transcription of fast-float's `compute_float::<f64>`
/// (which `core::num::dec2flt` also uses) restricted to normal results.
#[inline(always)]
pub fn eisel_lemire(q: i32, w: u64) -> Option<f64> {
    if !(Q_MIN..=Q_MAX).contains(&q) {
        return None;
    }
    let (hi, lo, lz) = product(q, w);
    if lo == u64::MAX && !(-27..=55).contains(&q) {
        return None;
    }
    let upperbit = (hi >> 63) as i32;
    let shift = upperbit + 64 - MANTISSA_BITS - 3;
    let mut mantissa = hi >> shift;
    let power2 = binary_exponent(q) + upperbit - lz as i32 + 1023;
    if power2 <= 0 {
        return None; // subnormal: not on this path
    }
    // Exactly halfway between two floats (only possible for small |q|): round to even.
    if lo <= 1 && (-4..=23).contains(&q) && mantissa & 3 == 1 && (mantissa << shift) == hi {
        mantissa &= !1;
    }
    let (mantissa, power2) = round_mantissa(mantissa, power2);
    if power2 >= 0x7FF {
        return None;
    }
    Some(f64::from_bits(mantissa | (power2 as u64) << MANTISSA_BITS))
}

#[cfg(test)]
mod tests {
    use super::parse;

    /// A small deterministic generator (SplitMix64), enough to spread test inputs.
    struct Mix(u64);
    impl Mix {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    /// Checks `text` against the standard library: where the fast parser decides, it must give
    /// the same bits and consume the whole text. Returns whether it decided.
    ///
    /// Each text is parsed alone and as the first cell of a row (where the common form's 25 bytes
    /// past the point fit), by the portable path and, where the CPU has SSE4.1, by
    /// [`parse_sse41`](super::parse_sse41).
    fn agrees(text: &str) -> bool {
        let want: f64 = text.parse().unwrap_or_else(|e| panic!("`{text}` is a test input Rust parses: {e}"));
        let row = in_row(text);
        let mut decided = false;
        for input in [text.as_bytes(), row.as_bytes()] {
            for (got, len) in parsers(input).into_iter().flatten() {
                assert_eq!(len, text.len(), "`{text}`: length");
                assert_eq!(got.to_bits(), want.to_bits(), "`{text}`: {got:e} != {want:e}");
                decided = true;
            }
        }
        decided
    }

    /// `text` followed by more cells, as in a file.
    fn in_row(text: &str) -> String {
        format!("{text},-9.805129374065986,0.0001460954826962423\n")
    }

    /// What each parser makes of `s`: the portable one and, where the CPU has it, the SSE4.1 one.
    fn parsers(s: &[u8]) -> Vec<Option<(f64, usize)>> {
        #[allow(unused_mut)]
        let mut out = vec![parse(s)];
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("ssse3") && is_x86_feature_detected!("sse4.1") {
            // SAFETY: the features were just detected.
            out.push(unsafe { super::parse_sse41(s) });
        }
        out
    }

    #[test]
    fn the_common_form_is_decided_in_a_row() {
        // Every value ryu lays out as `-?D.F` (|v| < 10, from 1e-5 on), as the writer does.
        let mut g = Mix(4);
        for _ in 0..400_000 {
            let exp = 1023 - 17 + g.below(20); // from 2^-17 ≈ 7.6e-6 to below 2^3 = 8
            let x = f64::from_bits((g.below(2) << 63) | (exp << 52) | (g.next() >> 12));
            let mut text = Vec::new();
            crate::csv::push_float(&mut text, x);
            let text = String::from_utf8(text).expect("ASCII");
            if text.contains('e') {
                continue;
            }
            let row = in_row(&text);
            // Decided by the common form itself, not by the general path behind it.
            for got in common_forms(row.as_bytes()) {
                assert_eq!(got, Some((x, text.len())), "`{text}`");
            }
        }
        for text in
            ["0.5", "-0.5", "1.0", "9.0", "0.1", "-0.0", "0.0", "7.25", "0.00001", "9.999999999999998"]
        {
            assert!(agrees(text), "`{text}`");
            let want: f64 = text.parse().expect("a number");
            for got in common_forms(in_row(text).as_bytes()) {
                let got = got.unwrap_or_else(|| panic!("`{text}` declined"));
                assert_eq!((got.0.to_bits(), got.1), (want.to_bits(), text.len()), "`{text}`");
            }
        }
    }

    /// What the common form alone makes of `s`, portable and (where the CPU has it) SSE4.1.
    fn common_forms(s: &[u8]) -> Vec<Option<(f64, usize)>> {
        #[allow(unused_mut)]
        let mut out = vec![super::common_form::<false>(s)];
        #[cfg(target_arch = "x86_64")]
        if is_x86_feature_detected!("ssse3") && is_x86_feature_detected!("sse4.1") {
            #[target_feature(enable = "ssse3,sse4.1")]
            fn sse41(s: &[u8]) -> Option<(f64, usize)> {
                super::common_form::<true>(s)
            }
            // SAFETY: the features were just detected.
            out.push(unsafe { sse41(s) });
        }
        out
    }

    #[test]
    fn shortest_round_trip_forms_of_random_doubles_parse_to_the_same_bits() {
        let mut g = Mix(1);
        let mut decided = 0;
        let n = 400_000;
        for _ in 0..n {
            // Finite doubles from about 1e-70 to 1e60, either sign.
            let exp = 1023 - 232 + g.below(432);
            let bits = (g.below(2) << 63) | (exp << 52) | (g.next() >> 12);
            let x = f64::from_bits(bits);
            for text in [format!("{x}"), format!("{x:e}"), format!("{x:.3}"), format!("{x:.12e}")] {
                decided += usize::from(agrees(&text));
            }
        }
        // The protocol writer's range (|x| from 1e-5 to 1e16 and exponent forms) is decided.
        assert!(decided > 2 * n, "only {decided} of {} decided", 4 * n);
    }

    #[test]
    fn random_decimal_strings_parse_to_the_same_bits() {
        let mut g = Mix(2);
        for _ in 0..400_000 {
            let digits = 1 + g.below(20) as usize;
            let mut text = String::new();
            if g.below(2) == 1 {
                text.push('-');
            }
            let int_digits = 1 + g.below(digits as u64) as usize;
            for k in 0..digits {
                if k == int_digits {
                    text.push('.');
                }
                // Runs of zeros are common in the protocol's small values.
                let d = if g.below(4) == 0 { 0 } else { g.below(10) };
                text.push(char::from(b'0' + d as u8));
            }
            if g.below(3) == 0 {
                text += &format!("e{}", g.below(100) as i64 - 60);
            }
            agrees(&text);
        }
    }

    #[test]
    fn exact_halfway_cases_round_to_even() {
        let mut g = Mix(3);
        let mut decided = 0;
        for _ in 0..20_000 {
            let m = (1u64 << 52) | (g.next() >> 12); // 53-bit significand
            // (2m + 1)·2^e is exactly halfway between two doubles for e ≥ 0 …
            for e in 0..=9 {
                let x = (2 * m + 1) << e;
                for w in [x - 1, x, x + 1] {
                    decided += usize::from(agrees(&w.to_string()));
                }
            }
            // … and (2m + 1)·2^−f = (2m + 1)·5^f / 10^f for small f.
            for f in 1..=3u32 {
                let w = (2 * m + 1) * 5u64.pow(f);
                for w in [w - 1, w, w + 1] {
                    let s = w.to_string();
                    let (int, frac) = s.split_at(s.len() - f as usize);
                    decided += usize::from(agrees(&format!("{int}.{frac}")));
                }
            }
        }
        assert!(decided > 20_000 * 30, "{decided}");
    }

    #[test]
    fn unusual_syntax_is_left_to_the_general_parser() {
        for text in [
            "", "-", ".5", "5.", "-.5", "+1.5", "1e", "1e+", "1e-", "1.5e", "inf", "NaN", " 1", "e5",
            "1e00001",
        ] {
            for input in [text.to_owned(), in_row(text)] {
                assert!(parsers(input.as_bytes()).iter().all(Option::is_none), "`{input}`");
            }
        }
        // More than 19 significant digits, or an exponent outside the table.
        for text in
            ["0.12345678901234567890", "12345678901234567890", "1e-80", "1e60", "123456789012.34567890"]
        {
            for input in [text.to_owned(), in_row(text)] {
                assert!(parsers(input.as_bytes()).iter().all(Option::is_none), "`{input}`");
            }
        }
        // What follows a number is not part of it (the caller checks the delimiter).
        assert_eq!(parse(b"1.5,2"), Some((1.5, 3)));
        assert_eq!(parse(b"-0.25\r\n"), Some((-0.25, 5)));
        assert_eq!(parse(b"1.5x"), Some((1.5, 3)));
        // Zeros, signs and leading zeros as Rust reads them.
        for text in
            ["0.0", "-0.0", "0", "-0", "00.5", "0.000000000000000000000001", "-9.805129374065986", "25.0"]
        {
            assert!(agrees(text), "`{text}`");
        }
        assert!(parse(b"-0.0").unwrap().0.is_sign_negative());
    }
}
