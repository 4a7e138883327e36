//! The number parser of the CSV fast path: `fast-float2` (exact: the value Rust's `str::parse`
//! gives, to the last bit, and where the number ends, so a cell is split and parsed in one pass)
//! behind the syntax gate the reader relies on. It declines (returns `None`) anything the
//! protocol's `parse_finite` should decide or reject with its own message: a cell that does not
//! start with `-` or a digit (blanks, `+`, `.5`, `inf`, `NaN`), one that ends in `.` or `e`, and
//! values that are not finite (`-inf`, `1e400`). Where it decides, the general parser would
//! give the same value; what follows the number is the caller's to check.

/// The finite number at the start of `s` and the number of bytes it spans, or `None` where the
/// general parser has to decide (see the module docs).
#[inline(always)]
pub fn parse(s: &[u8]) -> Option<(f64, usize)> {
    if !matches!(s.first(), Some(b'-' | b'0'..=b'9')) {
        return None;
    }
    let (v, len) = fast_float2::parse_partial::<f64, _>(s).ok()?;
    (v.is_finite() && len > 0 && s[len - 1].is_ascii_digit()).then_some((v, len))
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
    fn agrees(text: &str) -> bool {
        let want: f64 = text.parse().unwrap_or_else(|e| panic!("`{text}` is a test input Rust parses: {e}"));
        match parse(text.as_bytes()) {
            Some((got, len)) => {
                assert_eq!(len, text.len(), "`{text}`: length");
                assert_eq!(got.to_bits(), want.to_bits(), "`{text}`: {got:e} != {want:e}");
                true
            }
            None => false,
        }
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
        for text in ["", "-", "5.", "+1.5", "inf", "-inf", "NaN", "-nan", " 1", "e5", "1e400", "-1e400"] {
            assert_eq!(parse(text.as_bytes()), None, "`{text}`");
        }
        // What follows a number is not part of it (the caller checks the delimiter).
        assert_eq!(parse(b"1.5,2"), Some((1.5, 3)));
        assert_eq!(parse(b"-0.25\r\n"), Some((-0.25, 5)));
        assert_eq!(parse(b"1.5x"), Some((1.5, 3)));
        assert_eq!(parse(b"1e,"), Some((1.0, 1)));
        // Zeros, signs, leading zeros, long mantissas and far exponents as Rust reads them.
        for text in [
            "0.0",
            "-0.0",
            "0",
            "-0",
            "00.5",
            "-.5",
            "0.000000000000000000000001",
            "-9.805129374065986",
            "25.0",
            "0.12345678901234567890",
            "12345678901234567890",
            "1e-80",
            "1e60",
            "1e00001",
            "4.4e-115",
            "1e-400",
        ] {
            assert!(agrees(text), "`{text}`");
        }
        assert!(parse(b"-0.0").unwrap().0.is_sign_negative());
    }
}
