//! The validation vocabulary of the core: the one error type, the allowed range of a
//! value, and the check of one value against its range. A leaf module: it uses no other
//! module of the crate. Bad input is reported, never panicked on.

use std::fmt;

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

impl Error {
    /// The same error about a value that the caller knows by a longer name (e.g. the field
    /// `1` of `action[3]`): an out-of-range error's name becomes `prefix` + name.
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Error::OutOfRange { name, value, range, unit } => {
                Error::OutOfRange { name: format!("{prefix}{name}"), value, range, unit }
            }
            e => e,
        }
    }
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

/// The allowed range of a parameter, checked by [`check_field`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// Finite and strictly positive.
    Positive,
    /// Finite and zero or positive.
    NonNegative,
    /// Finite and strictly between the two bounds.
    Open(f64, f64),
    /// Finite and between the two bounds, both included.
    Closed(f64, f64),
    /// Finite, above the lower bound and at most the upper one: (lo, hi].
    OpenClosed(f64, f64),
    /// Finite, at least the lower bound and below the upper one: [lo, hi).
    ClosedOpen(f64, f64),
    /// A whole number between the two bounds, both included. Whole-number settings are
    /// bounded above too, so that no accepted value makes a call run for hours.
    Whole(u32, u32),
    /// One of the named choices (serde checks it when parsing).
    OneOf(&'static str),
    /// One of these names, from a registry's table (serde checks it when parsing); shown
    /// quoted, as [`Range::OneOf`] shows its choices.
    Names(&'static [&'static str]),
}

impl Range {
    /// Whether `x` lies in the range (NaN and infinities never do).
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && match *self {
                Range::Positive => x > 0.0,
                Range::NonNegative => x >= 0.0,
                Range::Open(lo, hi) => lo < x && x < hi,
                Range::Closed(lo, hi) => lo <= x && x <= hi,
                Range::OpenClosed(lo, hi) => lo < x && x <= hi,
                Range::ClosedOpen(lo, hi) => lo <= x && x < hi,
                Range::Whole(lo, hi) => f64::from(lo) <= x && x <= f64::from(hi),
                Range::OneOf(_) | Range::Names(_) => true,
            }
    }
}

impl Range {
    /// The same range with its bounds in degrees (for messages about angles).
    pub fn to_degrees(self) -> Range {
        match self {
            Range::Open(lo, hi) => Range::Open(round_deg(lo), round_deg(hi)),
            Range::Closed(lo, hi) => Range::Closed(round_deg(lo), round_deg(hi)),
            Range::OpenClosed(lo, hi) => Range::OpenClosed(round_deg(lo), round_deg(hi)),
            Range::ClosedOpen(lo, hi) => Range::ClosedOpen(round_deg(lo), round_deg(hi)),
            r => r,
        }
    }
}

fn round_deg(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Range::Positive => write!(f, "(0, inf)"),
            Range::NonNegative => write!(f, "[0, inf)"),
            Range::Open(lo, hi) => write!(f, "({lo}, {hi})"),
            Range::Closed(lo, hi) => write!(f, "[{lo}, {hi}]"),
            Range::OpenClosed(lo, hi) => write!(f, "({lo}, {hi}]"),
            Range::ClosedOpen(lo, hi) => write!(f, "[{lo}, {hi})"),
            Range::Whole(lo, hi) => write!(f, "whole numbers in [{lo}, {hi}]"),
            Range::OneOf(choices) => write!(f, "one of {choices}"),
            Range::Names(names) => {
                f.write_str("one of ")?;
                for (i, name) in names.iter().enumerate() {
                    write!(f, "{}{name:?}", if i == 0 { "" } else { ", " })?;
                }
                Ok(())
            }
        }
    }
}
