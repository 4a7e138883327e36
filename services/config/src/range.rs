//! Allowed ranges of config values, and numbers as messages show them.
//!
//! Every number a user writes has a range: a value outside it is rejected with the range, in
//! the unit its key names (`expected a duration in (0, 1e7] s, found 1e300`). The ranges are
//! wide (they reject what no sensor or vehicle does, not what is unusual), and they keep every
//! later computation finite: the products and sums the generators form from them stay far from
//! the largest f64.

use core::fmt;

/// An interval of allowed values; each end open or closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// `(lo, …`: `lo` itself is not allowed.
    pub lo_open: bool,
    /// `…, hi)`: `hi` itself is not allowed.
    pub hi_open: bool,
}

impl Range {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range { lo, hi, lo_open: false, hi_open: false }
    }

    /// `(lo, hi]`.
    pub const fn above(lo: f64, hi: f64) -> Range {
        Range { lo, hi, lo_open: true, hi_open: false }
    }

    /// `[-m, m]`.
    pub const fn symmetric(m: f64) -> Range {
        Range::closed(-m, m)
    }

    /// Whether `x` is in the range (never NaN).
    pub fn contains(&self, x: f64) -> bool {
        let lo = if self.lo_open { x > self.lo } else { x >= self.lo };
        let hi = if self.hi_open { x < self.hi } else { x <= self.hi };
        lo && hi
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.lo_open { '(' } else { '[' },
            num(self.lo),
            num(self.hi),
            if self.hi_open { ')' } else { ']' }
        )
    }
}

/// `x` as a message shows it: as written in plain digits (`3600`, `0.5`, `10000`), or in the
/// exponent form where that is shorter and the plain one has seven characters or more (`1e300`,
/// not 301 digits; `1e7` for ten million; `1e-9`).
pub fn num(x: f64) -> String {
    // Judged on the magnitude, so that a range reads the same at both ends.
    let (plain, exp) = (format!("{}", x.abs()), format!("{:e}", x.abs()));
    if x.is_finite() && plain.len() >= 7 && exp.len() < plain.len() {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_shown_in_their_shorter_form() {
        let cases = [
            (1e300, "1e300"),
            (1e7, "1e7"),
            (-1e4, "-10000"),
            (1e6, "1e6"),
            (-1e6, "-1e6"),
            (-100000.0, "-100000"),
            (4000.0, "4000"),
            (0.0001, "0.0001"),
            (12345678.0, "12345678"),
            (3600.0, "3600"),
            (100.0, "100"),
            (0.5, "0.5"),
            (1e-9, "1e-9"),
            (0.0, "0"),
            (-100.0, "-100"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (12345.0, "12345"),
        ];
        for (x, want) in cases {
            assert_eq!(num(x), want, "{x}");
        }
    }

    #[test]
    fn ranges_show_their_open_and_closed_ends() {
        assert_eq!(Range::above(0.0, 1e7).to_string(), "(0, 1e7]");
        assert_eq!(Range::symmetric(3600.0).to_string(), "[-3600, 3600]");
        let r = Range::above(0.0, 1.0);
        assert!(!r.contains(0.0) && r.contains(1.0) && !r.contains(f64::NAN) && !r.contains(f64::INFINITY));
        assert!(Range::closed(1.0, 1e6).contains(1.0));
    }
}
