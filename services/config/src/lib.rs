//! strapsim-config: how strapsim reads its TOML files (scenarios, IMU and denoise configs) so
//! that every error names the file, line, column and key, and says what was expected.
//!
//! Config structs use `#[serde(deny_unknown_fields)]` and wrap numbers in [`Value`]
//! (`toml::Spanned`), so that both the parser's errors (unknown key, wrong type) and the
//! validation after parsing (`bank_deg must be in (0, 80]`) point at the offending text.
//!
//! [`units`] holds the unit factors (standard gravity, degrees, hours, datasheet units) that
//! every crate converts with.

use core::cell::OnceCell;
use core::fmt;

use serde::de::DeserializeOwned;
use toml::de::DeTable;

mod range;
mod section;
pub mod units;

pub use range::{Range, num};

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
///
/// The text is parsed once, on first use, however many times it is read ([`Source::parse`],
/// [`Source::section`], [`Source::top_level_keys`]): the TOML parser runs at some 30 MB/s, so
/// that a scenario of 200 000 segments would pay a quarter of a second per reading.
#[derive(Clone)]
pub struct Source<'a> {
    pub file: &'a str,
    pub text: &'a str,
    /// Byte offset of the start of every line, built on the first [`Source::line_col`]: a
    /// document with one position per table (200 000 segments) would otherwise be scanned from
    /// its start once per table.
    line_starts: OnceCell<Vec<usize>>,
    /// The parsed document, with the spans of every key and value.
    doc: OnceCell<Result<Value<DeTable<'a>>, ConfigError>>,
}

impl core::fmt::Debug for Source<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Source").field("file", &self.file).field("bytes", &self.text.len()).finish()
    }
}

impl<'a> Source<'a> {
    pub fn new(file: &'a str, text: &'a str) -> Self {
        Self { file, text, line_starts: OnceCell::new(), doc: OnceCell::new() }
    }

    /// The parsed document (parsed on the first call).
    fn document(&self) -> Result<&Value<DeTable<'a>>, ConfigError> {
        self.doc
            .get_or_init(|| DeTable::parse(self.text).map_err(|e| self.toml_error(&e)))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// 1-based (line, column) of byte offset `pos`; the column counts characters.
    pub fn line_col(&self, pos: usize) -> (usize, usize) {
        let mut pos = pos.min(self.text.len());
        while !self.text.is_char_boundary(pos) {
            pos -= 1;
        }
        let starts = self.line_starts.get_or_init(|| {
            let breaks = self.text.bytes().enumerate().filter(|&(_, b)| b == b'\n').map(|(i, _)| i + 1);
            core::iter::once(0).chain(breaks).collect()
        });
        // The last line start at or before `pos` (the first is 0, so there is one).
        let line = starts.partition_point(|&s| s <= pos);
        let col = self.text[starts[line - 1]..pos].chars().count() + 1;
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
        let doc = self.document()?.clone();
        T::deserialize(toml::de::Deserializer::from(doc)).map_err(|e| self.toml_error(&e))
    }

    /// [`Source::parse`] for the last reading of a document: the parsed document is handed to
    /// `T` instead of copied (a later reading parses the text again).
    pub fn parse_last<T: DeserializeOwned>(&mut self) -> Result<T, ConfigError> {
        self.document()?;
        let doc = self.doc.take().expect("parsed above").expect("parsed without error above");
        T::deserialize(toml::de::Deserializer::from(doc)).map_err(|e| self.toml_error(&e))
    }

    /// A TOML parser error as a config error at its position, naming its key.
    fn toml_error(&self, e: &toml::de::Error) -> ConfigError {
        self.toml_error_or(e, None)
    }

    /// [`Source::toml_error`], at `fallback` when the error has no position of its own.
    fn toml_error_or(&self, e: &toml::de::Error, fallback: Option<usize>) -> ConfigError {
        let (line, column) = e.span().map(|s| s.start).or(fallback).map_or((0, 0), |pos| self.line_col(pos));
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
        key: impl fmt::Display,
        expected: &str,
        ok: impl Fn(f64) -> bool,
    ) -> Result<f64, ConfigError> {
        let x = *v.get_ref();
        if x.is_finite() && ok(x) {
            Ok(x)
        } else {
            Err(self.error(v, key.to_string(), format!("expected {expected}, found {}", num(x))))
        }
    }

    /// A finite number > 0.
    pub fn positive(&self, v: &Value<f64>, key: impl fmt::Display) -> Result<f64, ConfigError> {
        self.check(v, key, "a finite number > 0", |x| x > 0.0)
    }

    /// A finite number ≥ 0.
    pub fn non_negative(&self, v: &Value<f64>, key: impl fmt::Display) -> Result<f64, ConfigError> {
        self.check(v, key, "a finite number ≥ 0", |x| x >= 0.0)
    }

    /// Any finite number.
    pub fn finite(&self, v: &Value<f64>, key: impl fmt::Display) -> Result<f64, ConfigError> {
        self.check(v, key, "a finite number", |_| true)
    }

    /// A number in `range`, else `expected {what} in {range} {unit}, found …` (`what`: `a
    /// duration`; `unit` as the key names it, or empty).
    pub fn in_range(
        &self,
        v: &Value<f64>,
        key: impl fmt::Display,
        what: &str,
        range: Range,
        unit: &str,
    ) -> Result<f64, ConfigError> {
        let x = *v.get_ref();
        if range.contains(x) {
            Ok(x)
        } else {
            Err(self.error(
                v,
                key.to_string(),
                format!("expected {what} in {range}{}, found {}", unit_suffix(unit), num(x)),
            ))
        }
    }

    /// Every element finite.
    pub fn finite3(&self, v: &Value<[f64; 3]>, key: impl fmt::Display) -> Result<[f64; 3], ConfigError> {
        let a = *v.get_ref();
        if a.iter().all(|x| x.is_finite()) {
            Ok(a)
        } else {
            Err(self.error(v, key.to_string(), format!("expected three finite numbers, found {a:?}")))
        }
    }

    /// Every element in `range`, as [`Source::in_range`] says it.
    pub fn in_range3(
        &self,
        v: &Value<[f64; 3]>,
        key: impl fmt::Display,
        what: &str,
        range: Range,
        unit: &str,
    ) -> Result<[f64; 3], ConfigError> {
        let a = *v.get_ref();
        if a.iter().all(|&x| range.contains(x)) {
            Ok(a)
        } else {
            let found: Vec<String> = a.iter().map(|&x| num(x)).collect();
            Err(self.error(
                v,
                key.to_string(),
                format!("expected {what} in {range}{} each, found [{}]", unit_suffix(unit), found.join(", ")),
            ))
        }
    }
}

fn unit_suffix(unit: &str) -> String {
    if unit.is_empty() { String::new() } else { format!(" {unit}") }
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
    fn lines_and_columns_count_characters_from_the_start_of_the_line() {
        let src = Source::new("s.toml", "a = 1\n\nname = \"é€x\"\nb = 2");
        let x = src.text.find('x').unwrap();
        assert_eq!(src.line_col(0), (1, 1));
        assert_eq!(src.line_col(6), (2, 1));
        assert_eq!(src.line_col(x), (3, 11));
        // Inside a character: the character's own column; past the end: the end.
        assert_eq!(src.line_col(x - 1), (3, 10));
        assert_eq!(src.line_col(usize::MAX), (4, 6));
        assert_eq!(Source::new("e", "").line_col(3), (1, 1));
    }

    #[test]
    fn a_document_is_read_the_same_way_however_often() {
        let src = Source::new("s.toml", "rate_hz = 2\n[[item]]\nx = 1\n");
        let a: Demo = src.parse().unwrap();
        let b: Demo = src.parse().unwrap();
        assert_eq!((*a.rate_hz.get_ref(), a.rate_hz.span()), (*b.rate_hz.get_ref(), b.rate_hz.span()));
        let mut src = src;
        let c: Demo = src.parse_last().unwrap();
        assert_eq!(c.item.len(), 1);
        // After the last reading the text is parsed again.
        assert_eq!(src.top_level_keys().unwrap().len(), 2);
        let bad = Source::new("s.toml", "rate_hz = \n");
        assert_eq!(bad.parse::<Demo>().unwrap_err(), bad.parse::<Demo>().unwrap_err());
    }

    #[test]
    fn missing_fields_are_reported() {
        let err = Source::new("s.toml", "[[item]]\nx = 1\n").parse::<Demo>().unwrap_err();
        assert!(err.message.contains("missing field `rate_hz`"), "{err}");
    }
}
