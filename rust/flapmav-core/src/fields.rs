//! Field tables: the one place where a config's fields are declared, each with its meaning,
//! unit, default and allowed range (the model's `Params`, the environments' `EnvConfig` and
//! the studies' `SysidSetup` and `CouplingSetup` use it). The struct, its
//! `Default`, its range checks, its docs and the table that Python reads are all generated
//! from one declaration, so none of them can drift from the others.
//!
//! Overrides (from Python keyword arguments or config files) are applied key by key
//! through [`Table::with_overrides`], so that an error names the key at fault.

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};

use crate::error::{check_field, Error, Range};

/// What is known about one field of a config: the single source of its docs.
#[derive(Clone, Copy, Debug)]
pub struct FieldInfo {
    /// The field's name, as in config files and in Python.
    pub name: &'static str,
    /// Its unit ("1" for a pure number).
    pub unit: &'static str,
    /// Its meaning, with the MODEL.md section that defines it.
    pub doc: &'static str,
    /// Its allowed range.
    pub range: Range,
}

/// A field value that can be checked against its [`FieldInfo`].
pub trait Checked {
    /// Checks the value against `field.range`, naming the field in the error.
    fn check(&self, field: &FieldInfo) -> Result<(), Error>;
}

impl Checked for f64 {
    fn check(&self, field: &FieldInfo) -> Result<(), Error> {
        check_field(field.name, *self, field.range, field.unit)
    }
}

impl Checked for u32 {
    fn check(&self, field: &FieldInfo) -> Result<(), Error> {
        f64::from(*self).check(field)
    }
}

impl Checked for bool {
    fn check(&self, _: &FieldInfo) -> Result<(), Error> {
        Ok(())
    }
}

impl Checked for String {
    /// A name is checked against a [`Range::Names`] (a registry's names); any other range
    /// takes every string.
    fn check(&self, field: &FieldInfo) -> Result<(), Error> {
        match field.range {
            Range::Names(names) if !names.contains(&self.as_str()) => {
                Err(Error::Invalid(format!("{} = {self:?} is not {}", field.name, field.range)))
            }
            _ => Ok(()),
        }
    }
}

impl<T: Checked> Checked for Option<T> {
    fn check(&self, field: &FieldInfo) -> Result<(), Error> {
        self.as_ref().map_or(Ok(()), |v| v.check(field))
    }
}

impl<T: Checked, const N: usize> Checked for [T; N] {
    fn check(&self, field: &FieldInfo) -> Result<(), Error> {
        self.iter().try_for_each(|v| v.check(field))
    }
}

/// Implements [`Checked`] for enums whose every variant is valid (serde refuses any other
/// name when parsing).
macro_rules! checked_by_serde {
    ($($t:ty),*) => {
        $(impl $crate::fields::Checked for $t {
            fn check(&self, _: &$crate::fields::FieldInfo) -> Result<(), $crate::Error> {
                Ok(())
            }
        })*
    };
}
pub(crate) use checked_by_serde;

/// Declares a config struct from its field table: the struct with serde (defaults for
/// missing keys, unknown keys refused), its `Default`, the table `FIELDS`, and
/// `check_fields`, which checks every field against its range.
///
/// Each entry reads `/// doc` then `name: Type = default, "unit", range;`.
macro_rules! field_table {
    (
        $(#[$meta:meta])*
        pub struct $T:ident, table $FIELDS:ident;
        $( $(#[doc = $doc:literal])+ $name:ident : $ty:ty = $default:expr, $unit:literal, $range:expr; )*
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $T {
            $(
                $(#[doc = $doc])+
                #[doc = concat!("\n\nUnit: ", $unit, ". Default: `", stringify!($default), "`.")]
                pub $name: $ty,
            )*
        }

        impl Default for $T {
            fn default() -> Self {
                Self { $( $name: $default, )* }
            }
        }

        #[doc = concat!("The table of every field of [`", stringify!($T), "`]: name, unit, doc and range.")]
        pub const $FIELDS: &[$crate::fields::FieldInfo] = &[
            $( $crate::fields::FieldInfo {
                name: stringify!($name),
                unit: $unit,
                doc: concat!($($doc),+).trim_ascii(),
                range: $range,
            }, )*
        ];

        impl $T {
            /// Checks every field against its range in the table, in table order.
            fn check_fields(&self) -> Result<(), $crate::Error> {
                let mut fields = $FIELDS.iter();
                $( $crate::fields::Checked::check(&self.$name, fields.next().expect("one entry per field"))?; )*
                Ok(())
            }
        }
    };
}
pub(crate) use field_table;

/// One override as the caller gave it: a JSON value, or a number that JSON cannot hold
/// (NaN or an infinity), which is refused with the field's range.
#[derive(Clone, Debug, PartialEq)]
pub enum Setting {
    /// A value that JSON can hold.
    Json(Value),
    /// A non-finite number.
    NotFinite(f64),
}

/// A config declared by `field_table!`: serialisable, with a table and a full check.
pub trait Table: Serialize + DeserializeOwned + Default {
    /// The table of fields.
    const FIELDS: &'static [FieldInfo];
    /// What a field is called in messages ("parameter", "environment argument").
    const NOUN: &'static str;

    /// Checks every field against its range, and the relations between fields.
    fn validate(&self) -> Result<(), Error>;

    /// The config as a JSON object, one entry per field.
    fn to_map(&self) -> Map<String, Value> {
        match serde_json::to_value(self) {
            Ok(Value::Object(m)) => m,
            _ => unreachable!("a field table serialises to an object"),
        }
    }

    /// This config with `overrides` applied one by one (so that an error names the key at
    /// fault), then validated.
    fn with_overrides(&self, overrides: impl IntoIterator<Item = (String, Setting)>) -> Result<Self, Error> {
        let mut map = self.to_map();
        for (key, setting) in overrides {
            let Some(info) = Self::FIELDS.iter().find(|f| f.name == key) else {
                let names: Vec<_> = Self::FIELDS.iter().map(|f| f.name).collect();
                return Err(Error::Invalid(format!(
                    "unknown {} {key:?}; the {}s are: {}",
                    Self::NOUN,
                    Self::NOUN,
                    names.join(", ")
                )));
            };
            let value = match setting {
                Setting::Json(v) => v,
                Setting::NotFinite(x) => {
                    return Err(Error::OutOfRange { name: key, value: x, range: info.range, unit: info.unit })
                }
            };
            map.insert(key.clone(), value.clone());
            serde_json::from_value::<Self>(Value::Object(map.clone())).map_err(|e| {
                let e = escape_controls(&e.to_string());
                Error::Invalid(format!("{key} = {value}: {e}; the allowed range is {} ({})", info.range, info.unit))
            })?;
        }
        let c: Self =
            serde_json::from_value(Value::Object(map)).map_err(|e| Error::Invalid(escape_controls(&e.to_string())))?;
        c.validate()?;
        Ok(c)
    }

    /// Parses a TOML document of overrides and validates the result.
    fn from_toml_str(text: &str) -> Result<Self, Error> {
        let c: Self = toml::from_str(text).map_err(|e| toml_error::<Self>(text, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Parses a JSON object of overrides and validates the result.
    fn from_json_str(text: &str) -> Result<Self, Error> {
        let c: Self = serde_json::from_str(text).map_err(|e| json_error::<Self>(text, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Loads overrides from a `.toml` or `.json` file (chosen by the extension).
    fn from_path(path: &std::path::Path) -> Result<Self, Error> {
        let in_file = |m: String| Error::Config(format!("{}: {m}", path.display()));
        let parse: fn(&str) -> Result<Self, Error> = match path.extension().and_then(|e| e.to_str()) {
            Some("json") => Self::from_json_str,
            Some("toml") => Self::from_toml_str,
            other => return Err(in_file(format!("extension {other:?} is not one of \"toml\", \"json\""))),
        };
        let text =
            std::fs::read_to_string(path).map_err(|e| Error::Config(format!("cannot read {}: {e}", path.display())))?;
        parse(&text).map_err(|e| match e {
            Error::Config(m) => in_file(m),
            e => e,
        })
    }
}

/// The error of a TOML document that does not parse as a `T`, as one line that names the key
/// at fault: serde's message for a value of the wrong type or out of its integer type's
/// range ("invalid type: integer `0`, expected a boolean") names none.
pub(crate) fn toml_error<T: DeserializeOwned + Serialize + Default>(text: &str, e: toml::de::Error) -> Error {
    let message = one_line(e.message());
    let at_fault = toml::from_str::<toml::Table>(text).ok().and_then(|doc| {
        let base = toml::Value::try_from(T::default()).ok()?;
        key_at_fault(&base, &toml::Value::Table(doc), "", &|v: toml::Value| v.try_into::<T>().is_ok())
    });
    Error::Config(with_key(at_fault, message))
}

/// [`toml_error`] for a JSON document.
pub(crate) fn json_error<T: DeserializeOwned + Serialize + Default>(text: &str, e: serde_json::Error) -> Error {
    match serde_json::from_str::<Value>(text) {
        Ok(doc) => value_error::<T>(&doc, e),
        Err(_) => Error::Config(one_line(&e.to_string())),
    }
}

/// [`toml_error`] for a JSON value (a document already parsed, or built from Python's
/// arguments).
pub(crate) fn value_error<T: DeserializeOwned + Serialize + Default>(doc: &Value, e: serde_json::Error) -> Error {
    let message = one_line(&e.to_string());
    let at_fault = serde_json::to_value(T::default())
        .ok()
        .filter(|_| doc.is_object())
        .and_then(|base| key_at_fault(&base, doc, "", &|v: Value| serde_json::from_value::<T>(v).is_ok()));
    Error::Config(with_key(at_fault, message))
}

/// serde's message with its control characters escaped: it echoes a string value raw
/// ("unknown variant `a<newline>b`"), and a message is one line.
fn escape_controls(m: &str) -> String {
    m.chars().map(|c| if c.is_control() { c.escape_default().to_string() } else { c.to_string() }).collect()
}

fn one_line(m: &str) -> String {
    m.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn with_key(key: Option<String>, message: String) -> String {
    match key {
        Some(k) if !message.contains(&k) => format!("{k}: {message}"),
        _ => message,
    }
}

/// Sets every key of the TOML document `doc` into `base`, table into table: a key that
/// `doc` leaves out keeps `base`'s value.
pub(crate) fn merge_toml(base: &mut toml::Value, doc: &toml::Value) {
    merge(base, doc);
}

fn merge<D: Doc>(base: &mut D, doc: &D) {
    for (key, value) in doc.entries().unwrap_or_default() {
        match base.entry_mut(&key) {
            Some(inner) if inner.entries().is_some() && value.entries().is_some() => merge(inner, &value),
            _ => base.insert(&key, value),
        }
    }
}

/// A document value that [`key_at_fault`] walks: a TOML or a JSON value.
trait Doc: Clone {
    fn entries(&self) -> Option<Vec<(String, Self)>>;
    fn entry_mut(&mut self, key: &str) -> Option<&mut Self>;
    fn insert(&mut self, key: &str, value: Self);
}

impl Doc for toml::Value {
    fn entries(&self) -> Option<Vec<(String, Self)>> {
        self.as_table().map(|t| t.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
    }
    fn entry_mut(&mut self, key: &str) -> Option<&mut Self> {
        self.as_table_mut()?.get_mut(key)
    }
    fn insert(&mut self, key: &str, value: Self) {
        if let Some(t) = self.as_table_mut() {
            t.insert(key.to_owned(), value);
        }
    }
}

impl Doc for Value {
    fn entries(&self) -> Option<Vec<(String, Self)>> {
        self.as_object().map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
    }
    fn entry_mut(&mut self, key: &str) -> Option<&mut Self> {
        self.as_object_mut()?.get_mut(key)
    }
    fn insert(&mut self, key: &str, value: Self) {
        if let Some(m) = self.as_object_mut() {
            m.insert(key.to_owned(), value);
        }
    }
}

/// The first key of `doc` (a dotted path into nested tables) that, set alone into the
/// defaults `base`, makes them fail to parse (`parses`).
fn key_at_fault<D: Doc>(base: &D, doc: &D, prefix: &str, parses: &dyn Fn(D) -> bool) -> Option<String> {
    for (key, value) in doc.entries()? {
        let path = format!("{prefix}{key}");
        let mut trial = base.clone();
        match trial.entry_mut(&key) {
            // A nested table over a nested table: look inside it.
            Some(inner) if inner.entries().is_some() && value.entries().is_some() => {
                let sub = inner.clone();
                let found = key_at_fault(&sub, &value, &format!("{path}."), &|v: D| {
                    let mut whole = base.clone();
                    whole.insert(&key, v);
                    parses(whole)
                });
                if found.is_some() {
                    return found;
                }
            }
            _ => {
                trial.insert(&key, value);
                if !parses(trial) {
                    return Some(path);
                }
            }
        }
    }
    None
}

/// One named part of a flat array (a vehicle's state, an observation): the single source
/// of its place, unit and meaning, for the code that writes it, the code that reads it
/// and the docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// Its name.
    pub name: &'static str,
    /// Its first index.
    pub start: usize,
    /// How many values it holds.
    pub len: usize,
    /// The unit of its values.
    pub unit: &'static str,
    /// Its meaning.
    pub doc: &'static str,
}

impl Span {
    /// Its indices.
    pub const fn indices(&self) -> std::ops::Range<usize> {
        self.start..self.start + self.len
    }

    /// The index after it: where the next span starts.
    pub const fn end(&self) -> usize {
        self.start + self.len
    }
}

/// Whether `spans` tile 0..len without gaps or overlaps, in order.
pub fn tiles(spans: &[Span], len: usize) -> bool {
    spans.windows(2).all(|w| w[0].end() == w[1].start)
        && spans.first().map_or(len == 0, |s| s.start == 0)
        && spans.last().map_or(len == 0, |s| s.end() == len)
}

/// One named number of a record (a result type, a sample of a flight): the single source of
/// its name (with its unit), unit and meaning, and of how it is read.
pub struct Column<T> {
    /// Its name.
    pub name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Its meaning.
    pub doc: &'static str,
    /// Its value in a record.
    pub get: fn(&T) -> f64,
}

impl<T> Column<T> {
    /// A column.
    pub const fn new(name: &'static str, unit: &'static str, doc: &'static str, get: fn(&T) -> f64) -> Self {
        Column { name, unit, doc, get }
    }
}

impl<T> Clone for Column<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Column<T> {}

/// A record type with a table of its columns.
pub trait Record: Sized + 'static {
    /// Its columns, in order.
    const COLUMNS: &'static [Column<Self>];
}
