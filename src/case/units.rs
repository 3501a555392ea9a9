//! Times with units in a case file: a number of seconds, or a string `"<number> <unit>"`.

use std::fmt;

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::{DAY, HOUR, YEAR};

/// A duration or model time, s. In a case file either a number (seconds) or a string with a
/// unit: `"90 s"`, `"30 min"`, `"3 h"`, `"10 d"`, `"1.5 yr"` (a Julian year, 365.25 days).
/// Written back as seconds.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Seconds(pub f64);

/// The units a time may carry, with their length in seconds.
pub const TIME_UNITS: [(&str, f64); 5] = [
    ("s", 1.0),
    ("min", 60.0),
    ("h", HOUR),
    ("d", DAY),
    ("yr", YEAR),
];

impl Seconds {
    /// Parses `"<number> <unit>"` (or a bare number of seconds).
    ///
    /// # Errors
    /// A message naming the unit or number that is wrong.
    pub fn parse(text: &str) -> Result<Seconds, String> {
        let t = text.trim();
        let split = t
            .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
            .unwrap_or(t.len());
        let (number, unit) = (t[..split].trim(), t[split..].trim());
        let value: f64 = number
            .parse()
            .map_err(|_| format!("{text:?} is not a time: expected \"<number> <unit>\""))?;
        let scale = if unit.is_empty() {
            1.0
        } else {
            TIME_UNITS
                .iter()
                .find(|(u, _)| *u == unit)
                .map(|&(_, s)| s)
                .ok_or_else(|| {
                    let known: Vec<&str> = TIME_UNITS.iter().map(|(u, _)| *u).collect();
                    format!(
                        "unknown time unit {unit:?} in {text:?} (expected one of {})",
                        known.join(", ")
                    )
                })?
        };
        Ok(Seconds(value * scale))
    }
}

impl Serialize for Seconds {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.0)
    }
}

impl<'de> Deserialize<'de> for Seconds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Seconds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a time: seconds, or a string such as \"10 d\" or \"1.5 yr\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Seconds, E> {
                Ok(Seconds(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Seconds, E> {
                Ok(Seconds(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Seconds, E> {
                Ok(Seconds(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Seconds, E> {
                Seconds::parse(v).map_err(E::custom)
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_scale_and_errors_name_the_unit() {
        assert_eq!(Seconds::parse("90 s").unwrap().0, 90.0);
        assert_eq!(Seconds::parse("2 min").unwrap().0, 120.0);
        assert_eq!(Seconds::parse("3 h").unwrap().0, 3.0 * 3600.0);
        assert_eq!(Seconds::parse("10 d").unwrap().0, 864_000.0);
        assert_eq!(Seconds::parse("1.5 yr").unwrap().0, 1.5 * 365.25 * 86_400.0);
        assert_eq!(Seconds::parse("1e3").unwrap().0, 1000.0);
        assert_eq!(Seconds::parse("2.5e1 h").unwrap().0, 25.0 * 3600.0);
        let e = Seconds::parse("3 m").unwrap_err();
        assert!(e.contains("\"m\""), "{e}");
        assert!(Seconds::parse("soon").is_err());
    }
}
