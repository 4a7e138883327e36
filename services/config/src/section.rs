//! Tables of a document read one at a time: a scenario's core keys are one struct, each stage
//! reads its own table (`[imu]`, `[denoise]`) with its own type, and the document's top-level
//! keys are checked against the tables someone reads.

use serde::de::DeserializeOwned;
use toml::de::ValueDeserializer;

use crate::{ConfigError, Source};

impl Source<'_> {
    /// The top-level key `key` of the document as `T` (None if absent). Errors name the file,
    /// line and column as [`Source::parse`]'s do.
    pub fn section<T: DeserializeOwned>(&self, key: &str) -> Result<Option<T>, ConfigError> {
        let doc = self.document()?;
        let Some((_, value)) = doc.get_ref().iter().find(|(k, _)| k.get_ref() == key) else {
            return Ok(None);
        };
        let start = value.span().start;
        // As the reader of a whole document does, an error without a place is at the value.
        T::deserialize(ValueDeserializer::from(value.clone()))
            .map(Some)
            .map_err(|e| self.toml_error_or(&e, Some(start)))
    }

    /// The document's top-level keys with the byte offset where each is written.
    pub fn top_level_keys(&self) -> Result<Vec<(String, usize)>, ConfigError> {
        let doc = self.document()?;
        let mut keys: Vec<(String, usize)> =
            doc.get_ref().iter().map(|(k, v)| (k.get_ref().to_string(), v.span().start)).collect();
        keys.sort_by_key(|(_, pos)| *pos);
        Ok(keys)
    }

    /// Rejects a top-level key that is not in `known`, naming it where it is written.
    pub fn only_top_level(&self, known: &[&str]) -> Result<(), ConfigError> {
        for (key, pos) in self.top_level_keys()? {
            if !known.contains(&key.as_str()) {
                // The span of a table's value starts at its first key; point at its header.
                let header = self.text[..pos].rfind(&format!("[{key}")).unwrap_or(pos);
                return Err(self.error_at(
                    header,
                    key,
                    format!("unknown key or table, expected one of {}", known.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    use crate::{Source, Value};

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Gain {
        gain: Value<f64>,
    }

    #[test]
    fn a_section_is_read_with_the_spans_of_the_whole_document() {
        let text = "rate = 1\n\n[other]\nx = 2\n[stage]\ngain = 3.5\n";
        let src = Source::new("s.toml", text);
        let g: Gain = src.section("stage").unwrap().expect("present");
        assert_eq!(*g.gain.get_ref(), 3.5);
        assert_eq!(src.line_col(g.gain.span().start), (6, 8));
        assert!(src.section::<Gain>("missing").unwrap().is_none());
        let bad = Source::new("s.toml", "[stage]\ngain = 1\nloss = 2\n");
        let e = bad.section::<Gain>("stage").unwrap_err();
        assert_eq!((e.line, e.column), (3, 1));
        assert!(e.message.contains("unknown field `loss`"), "{e}");
    }

    #[test]
    fn unknown_top_level_keys_are_named_where_they_are_written() {
        let src = Source::new("s.toml", "rate = 1\n[stage]\ngain = 1\n\n[stgae]\ngain = 2\n");
        assert_eq!(src.top_level_keys().unwrap().len(), 3);
        let e = src.only_top_level(&["rate", "stage"]).unwrap_err();
        assert_eq!((e.line, e.column, e.key.as_str()), (5, 1, "stgae"));
        assert_eq!(e.message, "unknown key or table, expected one of rate, stage");
    }
}
