//! Conversions between Python objects and the core's values: JSON-like values, field
//! tables, records, spans. Generic over the core's types, so that no binding repeats a
//! schema: every name, default and unit comes from the core's tables.

use flapmav_core::{Column, FieldInfo, Record, Setting, Span, Table};
use numpy::ndarray::Dimension;
use numpy::{Element, PyArray, PyArray1, PyArrayMethods, PyReadonlyArray, PyReadwriteArray};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

use crate::errors::{no_attribute, not_finite, to_py as err, wrong_type};

/// A dict of the given keys and values: `py_dict!(py, "name" => x, "unit" => u)`, for the
/// rows of the core's tables.
macro_rules! py_dict {
    ($py:expr, $($key:literal => $value:expr),+ $(,)?) => {{
        let d = PyDict::new($py);
        $( d.set_item($key, $value)?; )+
        PyResult::Ok(d)
    }};
}
pub(crate) use py_dict;

/// A read-only view of the array argument `name`. numpy's own extraction of a
/// `PyReadonlyArray` panics (a PanicException in Python) when the array is being written
/// elsewhere (the same array passed as an output too); this is a ValueError naming it.
pub fn readonly<'py, T: Element, D: Dimension>(
    name: &str,
    a: &Bound<'py, PyArray<T, D>>,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    a.try_readonly().map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// A writable view of the array argument `name`: a ValueError naming it, not a panic, when the
/// array is not writeable or is borrowed already (e.g. the same array passed twice).
pub fn readwrite<'py, T: Element, D: Dimension>(
    name: &str,
    a: &Bound<'py, PyArray<T, D>>,
) -> PyResult<PyReadwriteArray<'py, T, D>> {
    a.try_readwrite().map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// A Python value as an override of the config field `name`: a JSON value, or a non-finite
/// number (which the core refuses with the field's range).
pub fn to_setting(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Setting> {
    if let Ok(x) = v.extract::<f64>() {
        if !x.is_finite() && !v.is_instance_of::<PyBool>() {
            return Ok(Setting::NotFinite(x));
        }
    }
    to_json(name, v).map(Setting::Json)
}

/// A Python value (None, bool, int, float, str, list, tuple, dict) as JSON; `name` is the
/// value's name in an error message.
pub fn to_json(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    Ok(if v.is_none() {
        Value::Null
    } else if v.is_instance_of::<PyBool>() {
        Value::Bool(v.extract()?)
    } else if v.is_instance_of::<PyInt>() {
        match (v.extract::<i64>(), v.extract::<u64>()) {
            (Ok(i), _) => Value::Number(Number::from(i)),
            (_, Ok(u)) => Value::Number(Number::from(u)),
            _ => return Err(PyValueError::new_err(format!("{name} = {v} is outside the range of a 64-bit integer"))),
        }
    } else if v.is_instance_of::<PyString>() {
        Value::String(v.extract()?)
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        Value::Array(v.try_iter()?.map(|x| to_json(name, &x?)).collect::<PyResult<_>>()?)
    } else if let Ok(d) = v.downcast::<PyDict>() {
        let mut m = Map::new();
        for (k, x) in d.iter() {
            let key: String = k.extract()?;
            let value = to_json(&format!("{name}.{key}"), &x)?;
            m.insert(key, value);
        }
        Value::Object(m)
    } else if let Ok(x) = v.extract::<f64>() {
        match Number::from_f64(x) {
            Some(n) => Value::Number(n),
            None => return Err(not_finite(name, x)),
        }
    } else {
        return Err(wrong_type(name, &v.get_type().name()?.to_string()));
    })
}

/// A JSON value as a Python object.
pub fn to_py(py: Python<'_>, v: &Value) -> PyResult<PyObject> {
    Ok(match v {
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => match n.as_i64() {
            Some(i) => i.into_pyobject(py)?.into_any().unbind(),
            None => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any().unbind(),
        },
        Value::String(s) => PyString::new(py, s).into_any().unbind(),
        Value::Null => py.None(),
        Value::Array(a) => {
            let items = a.iter().map(|x| to_py(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Object(m) => to_py_dict(py, m)?.into_any().unbind(),
    })
}

/// A JSON object as a Python dict.
pub fn to_py_dict<'py>(py: Python<'py>, m: &Map<String, Value>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in m {
        d.set_item(k, to_py(py, v)?)?;
    }
    Ok(d)
}

/// Anything serialisable as a Python object (through JSON).
pub fn serde_to_py<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<PyObject> {
    to_py(py, &serde_json::to_value(value).map_err(|e| err(flapmav_core::Error::Invalid(e.to_string())))?)
}

/// Keyword arguments as the core's overrides, in the order given.
pub fn settings(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, Setting)>> {
    kwargs.map_or(Ok(Vec::new()), |kw| {
        kw.iter()
            .map(|(k, v)| {
                let key: String = k.extract()?;
                let setting = to_setting(&key, &v)?;
                Ok((key, setting))
            })
            .collect()
    })
}

/// `base` with keyword overrides applied by the core, key by key.
pub fn with_overrides<T: Table>(base: &T, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<T> {
    base.with_overrides(settings(kwargs)?).map_err(err)
}

/// A field table as a list of dicts: name, unit, doc, allowed range and default.
pub fn fields<'py, T: Table>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let defaults = T::default().to_map();
    T::FIELDS
        .iter()
        .map(|f: &FieldInfo| {
            py_dict!(py, "name" => f.name, "unit" => f.unit, "doc" => f.doc, "range" => f.range.to_string(),
                "default" => to_py(py, &defaults[f.name])?)
        })
        .collect()
}

/// One field of a config, by name, for `__getattr__`.
pub fn field<T: Table>(py: Python<'_>, class: &str, table: &T, name: &str) -> PyResult<PyObject> {
    match table.to_map().get(name) {
        Some(v) => to_py(py, v),
        None => Err(no_attribute(class, name)),
    }
}

/// `dir()` of an object whose fields are read through `__getattr__`: its class's attributes
/// and the names given (tab completion).
pub fn dir_with<'py>(obj: &Bound<'py, PyAny>, names: impl IntoIterator<Item = &'static str>) -> PyResult<Vec<String>> {
    let mut all: Vec<String> = obj.get_type().dir()?.iter().map(|n| n.extract()).collect::<PyResult<_>>()?;
    all.extend(names.into_iter().map(str::to_owned));
    all.sort();
    Ok(all)
}

/// `Class(field=value, ...)` with the fields that differ from the defaults.
pub fn table_repr<T: Table>(class: &str, table: &T) -> String {
    let defaults = T::default().to_map();
    let changed: Vec<String> = table
        .to_map()
        .into_iter()
        .filter(|(k, v)| defaults.get(k) != Some(v))
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    format!("{class}({})", changed.join(", "))
}

/// One column of a record, by name, for `__getattr__`.
pub fn column<T: Record>(class: &str, record: &T, name: &str) -> PyResult<f64> {
    T::COLUMNS.iter().find(|c| c.name == name).map(|c| (c.get)(record)).ok_or_else(|| no_attribute(class, name))
}

/// `Class(column=value, ...)` with every column.
pub fn record_repr<T: Record>(class: &str, record: &T) -> String {
    let items: Vec<String> = T::COLUMNS.iter().map(|c| format!("{}={:.6e}", c.name, (c.get)(record))).collect();
    format!("{class}({})", items.join(", "))
}

/// Records as a dict of arrays, one per column.
pub fn columns<'py, T>(py: Python<'py>, table: &[Column<T>], records: &[T]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for c in table {
        d.set_item(c.name, PyArray1::from_iter(py, records.iter().map(c.get)))?;
    }
    Ok(d)
}

/// A column table's names, units and docs, as a list of dicts.
pub fn column_table<'py, T>(py: Python<'py>, table: &[Column<T>]) -> PyResult<Vec<Bound<'py, PyDict>>> {
    table.iter().map(|c| py_dict!(py, "name" => c.name, "unit" => c.unit, "doc" => c.doc)).collect()
}

/// A layout (named spans) as a list of dicts: name, start, len, unit, doc.
pub fn spans<'py>(py: Python<'py>, layout: &[Span]) -> PyResult<Vec<Bound<'py, PyDict>>> {
    layout
        .iter()
        .map(|s| py_dict!(py, "name" => s.name, "start" => s.start, "len" => s.len, "unit" => s.unit, "doc" => s.doc))
        .collect()
}

/// The Python methods of a result class over a core [`Record`]: `COLUMNS` (name, unit,
/// doc), its columns read as attributes, `dir()` and `repr()`.
macro_rules! record_class {
    ($py:ident, $core:ty, $name:literal) => {
        #[pyo3::pymethods]
        impl $py {
            /// The fields: name, unit and doc.
            #[classattr]
            #[allow(non_snake_case)]
            fn COLUMNS(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
                $crate::conv::column_table(py, <$core as flapmav_core::Record>::COLUMNS)
            }

            fn __getattr__(&self, name: &str) -> PyResult<f64> {
                $crate::conv::column($name, &self.0, name)
            }

            fn __dir__(slf: &Bound<'_, Self>) -> PyResult<Vec<String>> {
                $crate::conv::dir_with(slf.as_any(), <$core as flapmav_core::Record>::COLUMNS.iter().map(|c| c.name))
            }

            fn __repr__(&self) -> String {
                $crate::conv::record_repr($name, &self.0)
            }
        }
    };
}
pub(crate) use record_class;

/// The Python methods of a config class over a core [`Table`]: `Class(**overrides)`,
/// `replace`, `to_dict`, `fields()`, the fields read as attributes, `dir()`, `==` and
/// `repr()`; then the class's own methods, given as `$($extra)*`.
macro_rules! table_class {
    ($py:ident, $core:ty, $name:literal, { $($extra:tt)* }) => {
        #[pyo3::pymethods]
        impl $py {
            #[new]
            #[pyo3(signature = (**overrides))]
            fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                $crate::conv::with_overrides(&<$core>::default(), overrides).map($py)
            }

            /// A copy with some fields changed.
            #[pyo3(signature = (**overrides))]
            fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                $crate::conv::with_overrides(&self.0, overrides).map($py)
            }

            /// Every field as a dict of plain Python values.
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                $crate::conv::to_py_dict(py, &flapmav_core::Table::to_map(&self.0))
            }

            /// The table of fields: name, unit, doc, allowed range and default.
            #[staticmethod]
            fn fields(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
                $crate::conv::fields::<$core>(py)
            }

            fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<PyObject> {
                $crate::conv::field(py, $name, &self.0, name)
            }

            fn __dir__(slf: &Bound<'_, Self>) -> PyResult<Vec<String>> {
                $crate::conv::dir_with(slf.as_any(), <$core as flapmav_core::Table>::FIELDS.iter().map(|f| f.name))
            }

            fn __eq__(&self, other: &Self) -> bool {
                self.0 == other.0
            }

            fn __repr__(&self) -> String {
                $crate::conv::table_repr($name, &self.0)
            }

            $($extra)*
        }
    };
}
pub(crate) use table_class;
