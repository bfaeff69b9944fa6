//! The one error type of the core. Bad input is reported, never panicked on.

use std::fmt;

use crate::params::Range;

/// Why a request was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum Error {
    /// A value outside its allowed range (or not finite). The message names the
    /// parameter, its value and the range.
    OutOfRange {
        /// The parameter's name, as the user wrote it.
        name: String,
        /// The value given.
        value: f64,
        /// The allowed range.
        range: Range,
        /// The unit of the value and of the range.
        unit: &'static str,
    },
    /// An inconsistent combination of otherwise valid values.
    Invalid(String),
    /// A config file or document that cannot be read or parsed.
    Config(String),
    /// A computation that has no answer for these inputs (e.g. no hover trim).
    NoSolution(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::OutOfRange { name, value, range, unit } => match *unit {
                "1" => write!(f, "{name} = {value:?} is outside the allowed range {range}"),
                // Angles are radians inside the code; users think in degrees, so say both.
                "rad" => write!(
                    f,
                    "{name} = {value:?} rad ({:.6} deg) is outside the allowed range {range} rad ({} deg)",
                    value.to_degrees(),
                    range.to_degrees()
                ),
                _ => write!(f, "{name} = {value:?} {unit} is outside the allowed range {range} {unit}"),
            },
            Error::Invalid(m) | Error::NoSolution(m) => f.write_str(m),
            Error::Config(m) => write!(f, "config: {m}"),
        }
    }
}

impl std::error::Error for Error {}

/// Checks one value against its range; the error names `name`, `value` and the range.
pub fn check_field(name: &str, value: f64, range: Range, unit: &'static str) -> Result<(), Error> {
    if range.contains(value) {
        Ok(())
    } else {
        Err(Error::OutOfRange { name: name.to_owned(), value, range, unit })
    }
}
