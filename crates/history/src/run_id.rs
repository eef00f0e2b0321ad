//! Run ids: one per recorded run, unique across the plant (laptops record offline and send
//! later, so no counter can be shared): 122 random bits from the operating system, written as
//! an RFC 9562 version-4 UUID, the form PostgreSQL's `uuid` type reads.

use std::fmt;

/// A run's id, as `8-4-4-4-12` lowercase hex digits.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(transparent)]
pub struct RunId(String);

impl RunId {
    /// A new id. Fails only if the operating system has no random source to give.
    pub fn new() -> Result<RunId, std::io::Error> {
        let mut bytes = [0u8; 16];
        getrandom::fill(&mut bytes)
            .map_err(|e| std::io::Error::other(format!("no random numbers for a run id: {e}")))?;
        // Version 4 (random), variant 10 (RFC 9562, section 5.4).
        bytes[6] = (bytes[6] & 0x0f) | 0x40;
        bytes[8] = (bytes[8] & 0x3f) | 0x80;
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        Ok(RunId(format!(
            "{}-{}-{}-{}-{}",
            &hex[0..8],
            &hex[8..12],
            &hex[12..16],
            &hex[16..20],
            &hex[20..32]
        )))
    }

    /// Checks a stored or received id: 32 hex digits in the 8-4-4-4-12 groups (any UUID
    /// version, so ids of other builds stay readable); upper case is taken as lower.
    pub fn parse(text: &str) -> Option<RunId> {
        let text = text.to_ascii_lowercase();
        let groups: Vec<&str> = text.split('-').collect();
        let lengths: Vec<usize> = groups.iter().map(|g| g.len()).collect();
        let hex = groups
            .iter()
            .all(|g| g.chars().all(|c| c.is_ascii_hexdigit()));
        (lengths == [8, 4, 4, 4, 12] && hex).then_some(RunId(text))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_ids_are_version_4_and_distinct() {
        let ids: std::collections::BTreeSet<RunId> =
            (0..1000).map(|_| RunId::new().unwrap()).collect();
        assert_eq!(ids.len(), 1000);
        for id in &ids {
            let text = id.as_str();
            assert_eq!(RunId::parse(text).as_ref(), Some(id));
            assert_eq!(&text[14..15], "4", "{text}");
            assert!("89ab".contains(&text[19..20]), "{text}");
        }
    }

    #[test]
    fn malformed_ids_are_refused() {
        for bad in [
            "",
            "0123",
            "0123456789abcdef0123456789abcdef",
            "01234567-89ab-cdef-0123-456789abcdeg",
            "01234567-89ab-cdef-0123-456789abcdef-",
        ] {
            assert_eq!(RunId::parse(bad), None, "{bad}");
        }
        assert_eq!(
            RunId::parse("01234567-89AB-CDEF-0123-456789ABCDEF")
                .unwrap()
                .as_str(),
            "01234567-89ab-cdef-0123-456789abcdef"
        );
    }
}
