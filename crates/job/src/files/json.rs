//! Reading JSON text the way every tcfcal file is read: a UTF-8 byte-order mark (Windows
//! Notepad writes one) is skipped, a key given twice in one object is refused (serde_json
//! would keep the last one silently), and `format`/`version` are checked with messages that
//! say what is there, not only what is missing.

use std::collections::HashSet;
use std::fmt;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};

/// The byte-order mark some editors put at the start of a UTF-8 file.
const BOM: char = '\u{feff}';

/// The text without a leading byte-order mark.
pub fn without_bom(text: &str) -> &str {
    text.strip_prefix(BOM).unwrap_or(text)
}

/// The largest JSON file tcfcal reads, bytes: far more than the trace of the longest run.
pub const MAX_JSON_BYTES: u64 = 512 << 20;

/// Reads a text file (a regular file, at most [`MAX_JSON_BYTES`]: see
/// [`super::read_input`]), skipping a byte-order mark; a file that is not UTF-8 says so.
pub fn read_text(path: &std::path::Path) -> Result<String, super::FileError> {
    let shown = path.display().to_string();
    let bytes = super::read_input(path, "tcfcal file", MAX_JSON_BYTES)?;
    let text = String::from_utf8(bytes).map_err(|e| super::FileError::Syntax {
        path: shown,
        message: format!(
            "it is not UTF-8 text (byte {} is not; save it as UTF-8)",
            e.utf8_error().valid_up_to()
        ),
    })?;
    Ok(without_bom(&text).to_owned())
}

/// Parses JSON text (a byte-order mark skipped) into a value, refusing a key given twice.
/// The error is the message alone, for the caller to put the path in front.
pub fn parse_value(text: &str) -> Result<serde_json::Value, String> {
    let text = without_bom(text);
    let mut deserializer = serde_json::Deserializer::from_str(text);
    UniqueKeys {
        path: String::new(),
    }
    .deserialize(&mut deserializer)
    .and_then(|()| deserializer.end())
    .map_err(|e| e.to_string())?;
    serde_json::from_str(text).map_err(|e| e.to_string())
}

/// Checks a file's `version` field against the one this build reads: a string such as
/// `"1"` is named as a string; a missing field as missing.
pub fn check_version(value: &serde_json::Value, expected: u32) -> Result<(), VersionProblem> {
    match value.get("version") {
        None => Err(VersionProblem::Missing),
        Some(serde_json::Value::Number(n)) => match n.as_u64() {
            Some(v) if v == u64::from(expected) => Ok(()),
            Some(v) => Err(VersionProblem::Other(v)),
            None => Err(VersionProblem::NotAWholeNumber(n.to_string())),
        },
        Some(serde_json::Value::String(s)) => Err(VersionProblem::Text(s.clone())),
        Some(other) => Err(VersionProblem::NotAWholeNumber(other.to_string())),
    }
}

/// What is wrong with a `version` field.
#[derive(Debug, Clone, PartialEq)]
pub enum VersionProblem {
    Missing,
    /// Another version, a whole number.
    Other(u64),
    /// A string, e.g. `"1"`.
    Text(String),
    /// A fraction, a negative number, `true`, an object...
    NotAWholeNumber(String),
}

impl VersionProblem {
    /// The problem in words, for a field error (`Other` is worded by each format).
    pub fn describe(&self, expected: u32) -> String {
        match self {
            VersionProblem::Missing => "missing".into(),
            VersionProblem::Other(v) => format!("is {v}; this build reads version {expected}"),
            VersionProblem::Text(s) => format!(
                "is the string \"{s}\", not a number: write it without quotes, e.g. {expected}"
            ),
            VersionProblem::NotAWholeNumber(v) => {
                format!("is {v}, not a whole number: write {expected}")
            }
        }
    }
}

/// Walks a JSON document and fails at the first object that gives a key twice.
struct UniqueKeys {
    /// Where we are, e.g. `steps[3].motion`, for the message.
    path: String,
}

impl<'de> DeserializeSeed<'de> for UniqueKeys {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<(), D::Error> {
        deserializer.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for UniqueKeys {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }
    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }
    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }
    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let mut i = 0usize;
        while seq
            .next_element_seed(UniqueKeys {
                path: format!("{}[{i}]", self.path),
            })?
            .is_some()
        {
            i += 1;
        }
        Ok(())
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let mut seen = HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            let here = if self.path.is_empty() {
                key.clone()
            } else {
                format!("{}.{key}", self.path)
            };
            if !seen.insert(key) {
                return Err(de::Error::custom(format!(
                    "the key `{here}` is given twice; keep one (which one was meant cannot be guessed)"
                )));
            }
            map.next_value_seed(UniqueKeys { path: here })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_given_twice_is_named() {
        let err = parse_value(r#"{"A": 1, "B": {"x": 1, "x": 2}}"#).unwrap_err();
        assert!(err.contains("`B.x` is given twice"), "{err}");
        let err = parse_value(r#"{"A": 1, "A": 1}"#).unwrap_err();
        assert!(err.contains("`A` is given twice"), "{err}");
        let err = parse_value(r#"[{"k": 1}, {"k": 1, "k": 1}]"#).unwrap_err();
        assert!(err.contains("`[1].k`"), "{err}");
        assert!(parse_value(r#"[{"k": 1}, {"k": 1}]"#).is_ok());
    }

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let v = parse_value("\u{feff}{\"A\": 1}").unwrap();
        assert_eq!(v["A"], 1);
    }

    #[test]
    fn a_version_as_text_is_named_as_text() {
        let v = serde_json::json!({"version": "1"});
        let p = check_version(&v, 1).unwrap_err();
        assert_eq!(p, VersionProblem::Text("1".into()));
        assert!(p.describe(1).contains("string"), "{}", p.describe(1));
        assert_eq!(
            check_version(&serde_json::json!({}), 1),
            Err(VersionProblem::Missing)
        );
        assert_eq!(
            check_version(&serde_json::json!({"version": 1.5}), 1),
            Err(VersionProblem::NotAWholeNumber("1.5".into()))
        );
        assert!(check_version(&serde_json::json!({"version": 1}), 1).is_ok());
    }
}
