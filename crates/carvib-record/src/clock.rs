//! Wall-clock times of recordings: RFC 3339 (UTC) text and Unix-epoch nanoseconds, without a
//! date-time dependency (proleptic Gregorian calendar, no leap seconds — as Unix time).

use crate::{RecordError, Result};

const NS: u64 = 1_000_000_000;

/// Days since 1970-01-01 of a civil date (H. Hinnant's `days_from_civil`).
fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Civil date of a day count since 1970-01-01 (`civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (
        if m <= 2 {
            yoe + era * 400 + 1
        } else {
            yoe + era * 400
        },
        m,
        d,
    )
}

/// `unix_ns` as RFC 3339 in UTC, e.g. `2026-12-17T09:30:00.250Z` (fraction only when not 0,
/// in milli-, micro- or nanoseconds as needed).
pub fn format_rfc3339(unix_ns: u64) -> String {
    let secs = unix_ns / NS;
    let frac = unix_ns % NS;
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let s = secs % 86_400;
    let mut out = format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}",
        s / 3600,
        s / 60 % 60,
        s % 60
    );
    if frac != 0 {
        let digits = if frac % 1_000_000 == 0 {
            3
        } else if frac % 1000 == 0 {
            6
        } else {
            9
        };
        let f = format!("{frac:09}");
        out.push('.');
        out.push_str(&f[..digits]);
    }
    out.push('Z');
    out
}

/// A start time given as RFC 3339 (`2026-12-17T09:30:00Z`, `2026-12-17T10:30:00.5+01:00`,
/// a space instead of `T` is accepted) or as Unix seconds (`1797500000`, `1797500000.25`),
/// in nanoseconds since the Unix epoch. Times before 1970 are refused.
pub fn parse_time(text: &str) -> Result<u64> {
    let t = text.trim();
    let bad = |why: &str| {
        RecordError::Usage(format!(
            "start time `{text}`: {why}; expected RFC 3339 (e.g. 2026-12-17T09:30:00Z) or Unix seconds (e.g. 1797500000)"
        ))
    };
    if !t.is_empty() && t.chars().all(|c| c.is_ascii_digit() || c == '.') {
        let (int, frac) = t.split_once('.').unwrap_or((t, ""));
        if int.is_empty() || frac.contains('.') || frac.len() > 9 {
            return Err(bad("not a number of seconds with at most 9 decimals"));
        }
        let s: u64 = int.parse().map_err(|_| bad("too large"))?;
        let f: u64 = if frac.is_empty() {
            0
        } else {
            format!("{frac:0<9}")
                .parse()
                .map_err(|_| bad("bad fraction"))?
        };
        return s
            .checked_mul(NS)
            .and_then(|v| v.checked_add(f))
            .ok_or_else(|| bad("too large"));
    }
    let b = t.as_bytes();
    let num = |r: std::ops::Range<usize>| -> Result<u32> {
        let s = t.get(r).ok_or_else(|| bad("too short"))?;
        if s.is_empty() || !s.bytes().all(|c| c.is_ascii_digit()) {
            return Err(bad("not a date and time"));
        }
        s.parse().map_err(|_| bad("not a date and time"))
    };
    if b.len() < 20 || b[4] != b'-' || b[7] != b'-' || !matches!(b[10], b'T' | b't' | b' ') {
        return Err(bad("not a date and time"));
    }
    if b[13] != b':' || b[16] != b':' {
        return Err(bad("not a date and time"));
    }
    let (y, mo, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
    let (h, mi, s) = (num(11..13)?, num(14..16)?, num(17..19)?);
    let month_days = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    if !(1..=12).contains(&mo) {
        return Err(bad("month out of range"));
    }
    let dmax = month_days[mo as usize - 1] + u32::from(mo == 2 && leap);
    if d < 1 || d > dmax || h > 23 || mi > 59 || s > 59 {
        return Err(bad("day or time of day out of range"));
    }
    let mut i = 19;
    let mut frac_ns = 0u64;
    if b[i] == b'.' {
        let start = i + 1;
        i = start;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        let digits = &t[start..i];
        if digits.is_empty() || digits.len() > 9 {
            return Err(bad("fraction of a second: 1 to 9 digits"));
        }
        frac_ns = format!("{digits:0<9}").parse().expect("digits");
    }
    let offset_s: i64 = match &t[i..] {
        "Z" | "z" => 0,
        z if z.len() == 6 && (z.starts_with('+') || z.starts_with('-')) && &z[3..4] == ":" => {
            let oh = num(i + 1..i + 3)? as i64;
            let om = num(i + 4..i + 6)? as i64;
            if oh > 23 || om > 59 {
                return Err(bad("UTC offset out of range"));
            }
            let o = oh * 3600 + om * 60;
            if z.starts_with('-') {
                -o
            } else {
                o
            }
        }
        _ => return Err(bad("needs a UTC offset (`Z` or `+01:00`)")),
    };
    let secs =
        days_from_civil(y as i64, mo, d) * 86_400 + (h as i64) * 3600 + (mi as i64) * 60 + s as i64
            - offset_s;
    if secs < 0 {
        return Err(bad("before 1970-01-01T00:00:00Z"));
    }
    (secs as u64)
        .checked_mul(NS)
        .and_then(|v| v.checked_add(frac_ns))
        .ok_or_else(|| bad("too large"))
}

/// Now, in nanoseconds since the Unix epoch, to the millisecond.
pub fn now_ns() -> u64 {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    d.as_millis() as u64 * 1_000_000
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_known_values() {
        assert_eq!(format_rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(parse_time("1970-01-01T00:00:00Z").unwrap(), 0);
        // 2000-03-01 (after a leap day of a year divisible by 400).
        assert_eq!(
            parse_time("2000-03-01T00:00:00Z").unwrap(),
            951_868_800 * NS
        );
        assert_eq!(
            parse_time("2026-12-17T10:30:00.25+01:00").unwrap(),
            parse_time("2026-12-17T09:30:00.250Z").unwrap()
        );
        assert_eq!(parse_time("1797500000").unwrap(), 1_797_500_000 * NS);
        assert_eq!(
            parse_time("1797500000.000000001").unwrap(),
            1_797_500_000 * NS + 1
        );
        for t in [
            0u64,
            1,
            1_000_000,
            951_782_400 * NS,
            1_797_500_000_123_000_000,
            4_102_444_799_999_999_999,
        ] {
            assert_eq!(parse_time(&format_rfc3339(t)).unwrap(), t, "{t}");
        }
        for bad in [
            "",
            "yesterday",
            "2026-02-29T00:00:00Z",
            "2026-12-17T09:30:00",
            "2026-13-01T00:00:00Z",
            "1969-12-31T23:59:59Z",
            "1.2.3",
            "2026-12-17T09:30:00.1234567890Z",
        ] {
            assert!(parse_time(bad).is_err(), "{bad}");
        }
    }
}
