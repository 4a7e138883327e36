//! strapsim-config: how strapsim reads its TOML files (scenarios, IMU and denoise configs) so
//! that every error names the file, line, column and key, and says what was expected.
//!
//! Config structs use `#[serde(deny_unknown_fields)]` and wrap numbers in [`Value`]
//! (`toml::Spanned`), so that both the parser's errors (unknown key, wrong type) and the
//! validation after parsing (`bank_deg must be in (0, 80]`) point at the offending text.
//!
//! [`units`] holds the unit factors (standard gravity, degrees, hours, datasheet units) that
//! every crate converts with.

use serde::de::DeserializeOwned;

mod section;
pub mod units;

/// A config value with the byte range it came from.
pub type Value<T> = toml::Spanned<T>;

/// A configuration error, displayed as `file:line:column: key: message`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}:{column}: {key}{sep}{message}", sep = if key.is_empty() { "" } else { ": " })]
pub struct ConfigError {
    pub file: String,
    /// 1-based line; 0 when the error has no position.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
    /// Dotted key path (`segment[3].bank_deg`), empty when not known.
    pub key: String,
    pub message: String,
}

/// A TOML source text, for turning byte spans into lines and columns.
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl<'a> Source<'a> {
    pub fn new(file: &'a str, text: &'a str) -> Self {
        Self { file, text }
    }

    /// 1-based (line, column) of byte offset `pos`.
    pub fn line_col(&self, pos: usize) -> (usize, usize) {
        let pos = pos.min(self.text.len());
        let before = &self.text[..pos];
        let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    /// An error at byte offset `pos`.
    pub fn error_at(&self, pos: usize, key: impl Into<String>, message: impl Into<String>) -> ConfigError {
        let (line, column) = self.line_col(pos);
        ConfigError { file: self.file.to_owned(), line, column, key: key.into(), message: message.into() }
    }

    /// An error at the start of `value`.
    pub fn error<T>(
        &self,
        value: &Value<T>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> ConfigError {
        self.error_at(value.span().start, key, message)
    }

    /// Parses the whole text as `T`.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ConfigError> {
        toml::from_str(self.text).map_err(|e| self.toml_error(&e))
    }

    /// A TOML parser error as a config error at its position, naming its key.
    fn toml_error(&self, e: &toml::de::Error) -> ConfigError {
        let (line, column) = e.span().map_or((0, 0), |s| self.line_col(s.start));
        let err = ConfigError {
            file: self.file.to_owned(),
            line,
            column,
            key: String::new(),
            message: e.message().trim_end().to_owned(),
        };
        name_key(err, self.text)
    }

    /// Rejects a key that does not apply: `given` lists every optional key with where it is
    /// written ([`start`]), `allowed` the keys that apply to `owner` (`a \`ramp\` temperature
    /// profile`). The first key given but not allowed is reported as `key(name)`, e.g.
    /// `does not apply to a \`ramp\` temperature profile (its keys: start_c, end_c)`.
    pub fn only_keys(
        &self,
        given: &[(&str, Option<usize>)],
        allowed: &[&str],
        key: impl Fn(&str) -> String,
        owner: &str,
    ) -> Result<(), ConfigError> {
        for &(name, pos) in given {
            if let Some(pos) = pos
                && !allowed.contains(&name)
            {
                let keys = if allowed.is_empty() { "none".to_owned() } else { allowed.join(", ") };
                return Err(self.error_at(
                    pos,
                    key(name),
                    format!("does not apply to {owner} (its keys: {keys})"),
                ));
            }
        }
        Ok(())
    }

    /// Checks that `v` is finite and satisfies `ok`, else names `key` and the expectation.
    pub fn check(
        &self,
        v: &Value<f64>,
        key: &str,
        expected: &str,
        ok: impl Fn(f64) -> bool,
    ) -> Result<f64, ConfigError> {
        let x = *v.get_ref();
        if x.is_finite() && ok(x) {
            Ok(x)
        } else {
            Err(self.error(v, key, format!("expected {expected}, found {x}")))
        }
    }

    /// A finite number > 0.
    pub fn positive(&self, v: &Value<f64>, key: &str) -> Result<f64, ConfigError> {
        self.check(v, key, "a finite number > 0", |x| x > 0.0)
    }

    /// A finite number ≥ 0.
    pub fn non_negative(&self, v: &Value<f64>, key: &str) -> Result<f64, ConfigError> {
        self.check(v, key, "a finite number ≥ 0", |x| x >= 0.0)
    }

    /// Any finite number.
    pub fn finite(&self, v: &Value<f64>, key: &str) -> Result<f64, ConfigError> {
        self.check(v, key, "a finite number", |_| true)
    }

    /// Every element finite.
    pub fn finite3(&self, v: &Value<[f64; 3]>, key: &str) -> Result<[f64; 3], ConfigError> {
        let a = *v.get_ref();
        if a.iter().all(|x| x.is_finite()) {
            Ok(a)
        } else {
            Err(self.error(v, key, format!("expected three finite numbers, found {a:?}")))
        }
    }
}

/// Where an optional value is written (the start of its span), `None` when it is not given.
pub fn start<T>(v: &Option<Value<T>>) -> Option<usize> {
    v.as_ref().map(|v| v.span().start)
}

/// The TOML parser's errors (unknown key, wrong type or shape) carry a position but no key:
/// name the key written on the error's line, under the table it is in (`gyro.arw_deg_sqrt_h`).
/// Errors that already have a key, or whose line holds no `key =`, are returned as they are.
fn name_key(mut e: ConfigError, text: &str) -> ConfigError {
    if !e.key.is_empty() || e.line == 0 {
        return e;
    }
    let mut table = String::new();
    for (n, line) in text.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if let Some(h) = t.strip_prefix('[') {
            table = h.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_owned();
        } else if n + 1 == e.line
            && let Some((k, _)) = t.split_once('=')
        {
            let k = k.trim();
            if !k.is_empty() && k.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
                e.key = if table.is_empty() { k.to_owned() } else { format!("{table}.{k}") };
            }
        }
        if n + 1 >= e.line {
            break;
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Demo {
        rate_hz: Value<f64>,
        #[serde(default)]
        item: Vec<Item>,
    }
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Item {
        x: f64,
    }

    #[test]
    fn unknown_keys_are_reported_with_line_and_column() {
        let src = Source::new("s.toml", "rate_hz = 1\n[[item]]\nx = 1\n[[item]]\n  y = 2\n");
        let err = src.parse::<Demo>().unwrap_err();
        assert_eq!((err.line, err.column), (5, 3), "{err}");
        assert!(err.to_string().starts_with("s.toml:5:3: item.y: unknown field `y`"), "{err}");
    }

    #[test]
    fn validation_errors_point_at_the_value() {
        let src = Source::new("s.toml", "# c\nrate_hz = nan\n");
        let d: Demo = src.parse().unwrap();
        let err = src.positive(&d.rate_hz, "rate_hz").unwrap_err();
        assert_eq!(err.to_string(), "s.toml:2:11: rate_hz: expected a finite number > 0, found NaN");
        let src = Source::new("s.toml", "rate_hz = -3\n");
        let d: Demo = src.parse().unwrap();
        assert!(src.positive(&d.rate_hz, "rate_hz").is_err());
        assert_eq!(src.non_negative(&Value::new(0..0, 0.0), "k"), Ok(0.0));
    }

    #[test]
    fn missing_fields_are_reported() {
        let err = Source::new("s.toml", "[[item]]\nx = 1\n").parse::<Demo>().unwrap_err();
        assert!(err.message.contains("missing field `rate_hz`"), "{err}");
    }
}
