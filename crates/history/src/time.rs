//! Time stamps of the history: unix seconds (UTC) and their RFC 3339 text, without a date
//! crate (the history needs "now", printing, and reading the dates of a filter).

/// Seconds since 1970-01-01T00:00:00Z now (0 if the clock is before 1970).
pub fn now_unix_s() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_secs()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

/// The civil date (year, month 1..=12, day 1..=31) of a day count since 1970-01-01
/// (H. Hinnant's `civil_from_days`, exact for the proleptic Gregorian calendar).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// The day count since 1970-01-01 of a civil date (H. Hinnant's `days_from_civil`).
fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = i64::from((month + 9) % 12);
    let doy = (153 * mp + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Reads `2026-12-13` (midnight UTC) or `2026-12-13T12:05:00Z` / `2026-12-13T12:05Z` as unix
/// seconds; `None` for anything else or a date that does not exist.
pub fn parse_utc(text: &str) -> Option<i64> {
    let (date, time) = match text.split_once(['T', ' ']) {
        Some((d, t)) => (
            d,
            Some(t.strip_suffix('Z').or_else(|| t.strip_suffix(" UTC"))?),
        ),
        None => (text, None),
    };
    let mut parts = date.splitn(3, '-');
    let year: i64 = parts.next()?.parse().ok()?;
    let month: u32 = parts.next()?.parse().ok()?;
    let day: u32 = parts.next()?.parse().ok()?;
    if !(1..=9999).contains(&year) {
        return None;
    }
    let days = days_from_civil(year, month, day);
    // Refuses 2026-02-30 and the like: the date must come back as written.
    if civil_from_days(days) != (year, month, day) {
        return None;
    }
    let seconds = match time {
        None => 0,
        Some(t) => {
            let fields: Vec<&str> = t.split(':').collect();
            let (h, m, s) = match fields.as_slice() {
                [h, m] => (h.parse::<i64>().ok()?, m.parse::<i64>().ok()?, 0),
                [h, m, s] => (h.parse().ok()?, m.parse().ok()?, s.parse().ok()?),
                _ => return None,
            };
            if !(0..24).contains(&h) || !(0..60).contains(&m) || !(0..60).contains(&s) {
                return None;
            }
            h * 3600 + m * 60 + s
        }
    };
    Some(days * 86_400 + seconds)
}

fn parts(unix_s: i64) -> (i64, u32, u32, i64, i64, i64) {
    let (year, month, day) = civil_from_days(unix_s.div_euclid(86_400));
    let second_of_day = unix_s.rem_euclid(86_400);
    (
        year,
        month,
        day,
        second_of_day / 3600,
        second_of_day / 60 % 60,
        second_of_day % 60,
    )
}

/// `2026-12-13T12:05:00Z`.
pub fn rfc3339(unix_s: i64) -> String {
    let (y, mo, d, h, mi, s) = parts(unix_s);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// `2026-12-13 12:05 UTC`: the instant as a report prints it.
pub fn minutes_utc(unix_s: i64) -> String {
    let (y, mo, d, h, mi, _) = parts(unix_s);
    format!("{y:04}-{mo:02}-{d:02} {h:02}:{mi:02} UTC")
}

/// `12:05:00 UTC`: the time of day, as the app's log prints it.
pub fn time_of_day_utc(unix_s: i64) -> String {
    let (_, _, _, h, mi, s) = parts(unix_s);
    format!("{h:02}:{mi:02}:{s:02} UTC")
}

/// `20261213T120500Z`: the same instant for file names (no colons, sorts by time).
pub fn compact(unix_s: i64) -> String {
    let (y, mo, d, h, mi, s) = parts(unix_s);
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_instants_print_as_rfc3339() {
        // Independent figures: `date -u -d @N` for each.
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339(1_798_761_599), "2026-12-31T23:59:59Z");
        assert_eq!(rfc3339(-1), "1969-12-31T23:59:59Z");
        assert_eq!(compact(1_781_352_300), "20260613T120500Z");
    }

    #[test]
    fn dates_are_read_back_as_printed() {
        for t in [0, 951_782_400, 1_798_761_599, 1_781_352_300] {
            assert_eq!(parse_utc(&rfc3339(t)), Some(t));
        }
        assert_eq!(parse_utc("2026-06-13"), Some(1_781_308_800));
        assert_eq!(parse_utc("2026-06-13T12:05Z"), Some(1_781_352_300));
        for bad in [
            "2026-02-30",
            "2026-13-01",
            "yesterday",
            "2026-06-13T25:00Z",
            "2026-06-13T12:05",
        ] {
            assert_eq!(parse_utc(bad), None, "{bad}");
        }
    }

    #[test]
    fn every_day_follows_the_one_before() {
        // Walking day by day from 1969 to 2101 never skips or repeats a date.
        let mut previous = civil_from_days(-400);
        for days in -399..47_500 {
            let (y, m, d) = civil_from_days(days);
            let (py, pm, pd) = previous;
            let next_day = (y, m, d) == (py, pm, pd + 1);
            let next_month = d == 1 && ((y == py && m == pm + 1) || (y == py + 1 && m == 1));
            assert!(next_day || next_month, "{previous:?} -> {:?}", (y, m, d));
            previous = (y, m, d);
        }
    }
}
