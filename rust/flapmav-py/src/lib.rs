//! `flapmav_env._core`: the thin PyO3 layer over `flapmav-core`.
//!
//! Each function borrows its arguments, calls the core (with the GIL released where the
//! work is large) and converts the result. No physics lives here.

mod conv;
mod errors;

use flapmav_core as core;
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::exceptions::{PyAttributeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use errors::to_py;

/// Every parameter of the model (MODEL.md §1), with the defaults of the Rust core.
///
/// `Params(**overrides)` starts from the defaults; `Params.from_file(path)` reads a TOML
/// or JSON file. Fields are read as attributes; `Params.fields()` documents them.
#[pyclass(frozen, module = "flapmav_env._core", name = "Params")]
#[derive(Clone)]
pub struct PyParams(pub core::Params);

impl PyParams {
    fn as_json(&self) -> serde_json::Map<String, Value> {
        match serde_json::to_value(&self.0) {
            Ok(Value::Object(m)) => m,
            _ => unreachable!("Params serialises to an object"),
        }
    }

    /// `base` with the overrides applied one by one, so an error names the key at fault.
    fn with_overrides(base: &core::Params, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut map = PyParams(base.clone()).as_json();
        if let Some(kw) = overrides {
            for (k, v) in kw.iter() {
                let key: String = k.extract()?;
                let Some(info) = core::FIELDS.iter().find(|f| f.name == key) else {
                    let names: Vec<_> = core::FIELDS.iter().map(|f| f.name).collect();
                    return Err(PyValueError::new_err(format!(
                        "unknown parameter {key:?}; the parameters are: {}",
                        names.join(", ")
                    )));
                };
                if let Ok(x) = v.extract::<f64>() {
                    if !x.is_finite() {
                        // JSON holds no NaN or infinity: refuse them here, with the field's range.
                        return Err(to_py(core::Error::OutOfRange {
                            name: key,
                            value: x,
                            range: info.range,
                            unit: info.unit,
                        }));
                    }
                }
                let value = conv::to_json(&key, &v)?;
                map.insert(key.clone(), value.clone());
                serde_json::from_value::<core::Params>(Value::Object(map.clone())).map_err(|e| {
                    PyValueError::new_err(format!(
                        "{key} = {value}: {e}; the allowed range is {} ({})",
                        info.range, info.unit
                    ))
                })?;
            }
        }
        let p: core::Params =
            serde_json::from_value(Value::Object(map)).map_err(|e| PyValueError::new_err(e.to_string()))?;
        p.validate().map_err(to_py)?;
        Ok(PyParams(p))
    }
}

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Self::with_overrides(&core::Params::default(), overrides)
    }

    /// Reads overrides of the defaults from a `.toml` or `.json` file.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        core::Params::from_path(&path).map(PyParams).map_err(to_py)
    }

    /// A copy with some fields changed.
    #[pyo3(signature = (**overrides))]
    fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Self::with_overrides(&self.0, overrides)
    }

    /// Every field as a dict of plain Python numbers.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        conv::to_py_dict(py, &self.as_json())
    }

    /// The config as a JSON document (a valid config file).
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.0).unwrap_or_default()
    }

    /// The table of fields: name, unit, doc, allowed range and default.
    #[staticmethod]
    fn fields<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let defaults = PyParams(core::Params::default()).as_json();
        core::FIELDS
            .iter()
            .map(|f| {
                let d = PyDict::new(py);
                d.set_item("name", f.name)?;
                d.set_item("unit", f.unit)?;
                d.set_item("doc", f.doc)?;
                d.set_item("range", f.range.to_string())?;
                d.set_item("default", conv::to_py(py, &defaults[f.name])?)?;
                Ok(d)
            })
            .collect()
    }

    /// The body weight m_body * g (N): the unit "bw".
    #[getter(weight_N)]
    fn weight(&self) -> f64 {
        self.0.weight()
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<PyObject> {
        match self.as_json().get(name) {
            Some(v) => conv::to_py(py, v),
            None => Err(PyAttributeError::new_err(format!("Params has no field {name:?}"))),
        }
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.0 == other.0
    }

    fn __repr__(&self) -> String {
        let defaults = PyParams(core::Params::default()).as_json();
        let changed: Vec<String> = self
            .as_json()
            .into_iter()
            .filter(|(k, v)| defaults.get(k) != Some(v))
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        format!("Params({})", changed.join(", "))
    }
}

/// Stroke-averaged forces (N, right wing, body axes) and powers (W) over one periodic cycle.
#[pyclass(frozen, module = "flapmav_env._core", name = "StrokeAverages")]
pub struct PyStrokeAverages(core::StrokeAverages);

#[pymethods]
impl PyStrokeAverages {
    /// Mean lift (N), along body z.
    #[getter(lift_N)]
    fn lift(&self) -> f64 {
        self.0.lift
    }
    /// Mean forward thrust (N), along body x.
    #[getter(thrust_N)]
    fn thrust(&self) -> f64 {
        self.0.thrust
    }
    /// Mean outward force (N), away from the body's mid-plane.
    #[getter(lateral_N)]
    fn lateral(&self) -> f64 {
        self.0.lateral
    }
    /// Mean stroke power (W).
    #[getter(stroke_power_W)]
    fn stroke_power(&self) -> f64 {
        self.0.stroke_power
    }
    /// Mean impedance-actuator power (W).
    #[getter(impedance_power_W)]
    fn impedance_power(&self) -> f64 {
        self.0.impedance_power
    }
    /// Smallest pitch angle over the cycle (rad).
    #[getter]
    fn pitch_min(&self) -> f64 {
        self.0.pitch_min
    }
    /// Largest pitch angle over the cycle (rad).
    #[getter]
    fn pitch_max(&self) -> f64 {
        self.0.pitch_max
    }
    fn __repr__(&self) -> String {
        let a = &self.0;
        format!(
            "StrokeAverages(lift_N={:.6e}, thrust_N={:.6e}, lateral_N={:.6e}, stroke_power_W={:.6e}, impedance_power_W={:.3e}, pitch_min={:.6}, pitch_max={:.6})",
            a.lift, a.thrust, a.lateral, a.stroke_power, a.impedance_power, a.pitch_min, a.pitch_max
        )
    }
}

/// The hover trim: k_op and the lift peak (MODEL.md §5).
#[pyclass(frozen, module = "flapmav_env._core", name = "Trim")]
pub struct PyTrim(core::Trim);

#[pymethods]
impl PyTrim {
    /// k_op (N*m/rad): two wings lift one body weight, on the stiff side of the peak.
    #[getter]
    fn k_op(&self) -> f64 {
        self.0.k_op
    }
    /// Lift of one wing at k_op (N).
    #[getter(lift_N)]
    fn lift(&self) -> f64 {
        self.0.lift
    }
    /// The stiffness of largest lift (N*m/rad).
    #[getter]
    fn k_peak(&self) -> f64 {
        self.0.k_peak
    }
    /// The largest lift of one wing (N).
    #[getter(peak_lift_N)]
    fn peak_lift(&self) -> f64 {
        self.0.peak_lift
    }
    fn __repr__(&self) -> String {
        format!(
            "Trim(k_op={:.6e}, lift_N={:.6e}, k_peak={:.6e}, peak_lift_N={:.6e})",
            self.0.k_op, self.0.lift, self.0.k_peak, self.0.peak_lift
        )
    }
}

fn params_or_default(params: Option<&PyParams>) -> core::Params {
    params.map_or_else(core::Params::default, |p| p.0.clone())
}

fn stroke_of(
    p: &core::Params,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    bias: Option<f64>,
) -> core::Stroke {
    let n = p.nominal_stroke();
    core::Stroke {
        amplitude: amplitude.unwrap_or(n.amplitude),
        omega: omega.unwrap_or(n.omega),
        split: split.unwrap_or(n.split),
        bias: bias.unwrap_or(n.bias),
    }
}

/// Stroke averages of one wing, body fixed (MODEL.md §5). Angles in rad, k_rot in N*m/rad;
/// a stroke field left as None takes its nominal value from `params`.
#[pyfunction]
#[pyo3(signature = (krot, psi0 = 0.0, *, bias = None, amplitude = None, omega = None, split = None, params = None))]
#[allow(clippy::too_many_arguments)]
fn stroke_average(
    py: Python<'_>,
    krot: f64,
    psi0: f64,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
) -> PyResult<PyStrokeAverages> {
    let p = params_or_default(params);
    let cmd = core::WingCommand {
        impedance: core::ImpedanceCommand { krot, psi0 },
        stroke: stroke_of(&p, amplitude, omega, split, bias),
    };
    py.allow_threads(|| core::stroke_average(&p, &cmd)).map(PyStrokeAverages).map_err(to_py)
}

/// A named column of a batch result.
type Column = (&'static str, fn(&core::StrokeAverages) -> f64);

/// Stroke averages for arrays of k_rot and psi0 (same length), in parallel over `threads`
/// threads (0: all cores) with the GIL released. Returns a dict of arrays named like the
/// fields of `StrokeAverages`.
#[pyfunction]
#[pyo3(signature = (krot, psi0, *, bias = None, amplitude = None, omega = None, split = None, params = None, threads = 0))]
#[allow(clippy::too_many_arguments)]
fn stroke_average_batch<'py>(
    py: Python<'py>,
    krot: PyReadonlyArray1<'py, f64>,
    psi0: PyReadonlyArray1<'py, f64>,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_or_default(params);
    let stroke = stroke_of(&p, amplitude, omega, split, bias);
    let (krot, psi0) = (krot.as_slice()?, psi0.as_slice()?);
    if krot.len() != psi0.len() {
        return Err(PyValueError::new_err(format!(
            "krot and psi0 differ in length: {} and {}",
            krot.len(),
            psi0.len()
        )));
    }
    let cmds: Vec<_> = krot
        .iter()
        .zip(psi0)
        .map(|(&krot, &psi0)| core::WingCommand { impedance: core::ImpedanceCommand { krot, psi0 }, stroke })
        .collect();
    let out = py.allow_threads(|| core::stroke_average_batch(&p, &cmds, threads)).map_err(to_py)?;
    let d = PyDict::new(py);
    let columns: [Column; 7] = [
        ("lift_N", |a| a.lift),
        ("thrust_N", |a| a.thrust),
        ("lateral_N", |a| a.lateral),
        ("stroke_power_W", |a| a.stroke_power),
        ("impedance_power_W", |a| a.impedance_power),
        ("pitch_min", |a| a.pitch_min),
        ("pitch_max", |a| a.pitch_max),
    ];
    for (name, get) in columns {
        d.set_item(name, PyArray1::from_iter(py, out.iter().map(get)))?;
    }
    Ok(d)
}

fn maneuver_of(maneuver: &str) -> PyResult<core::maneuver::Maneuver> {
    if core::maneuver::MANEUVERS.contains(&maneuver) {
        core::maneuver::Maneuver::builtin(maneuver)
    } else if maneuver.ends_with(".toml") || maneuver.ends_with(".csv") {
        core::maneuver::Maneuver::from_path(std::path::Path::new(maneuver))
    } else {
        core::maneuver::Maneuver::builtin(maneuver) // names the choices in its error
    }
    .map_err(to_py)
}

fn flight_config_of(gains_json: Option<&str>) -> PyResult<core::control::FlightConfig> {
    gains_json
        .map_or_else(|| Ok(core::control::FlightConfig::default()), core::control::FlightConfig::from_json_str)
        .map_err(to_py)
}

/// The default flight config (gains and limits) as a JSON document.
#[pyfunction]
fn default_flight_config_json() -> String {
    serde_json::to_string(&core::control::FlightConfig::default()).unwrap_or_default()
}

/// Reads a flight config (TOML) file and returns it as JSON, checked.
#[pyfunction]
fn load_flight_config_json(path: std::path::PathBuf) -> PyResult<String> {
    let c = core::control::FlightConfig::from_path(&path).map_err(to_py)?;
    Ok(serde_json::to_string(&c).unwrap_or_default())
}

/// The reference of a maneuver (a built-in name or a waypoint file) at the times `t` (s):
/// a dict of arrays x, y, z (m) and vx, vy, vz (m/s), and its default duration (s).
#[pyfunction]
fn maneuver_reference<'py>(
    py: Python<'py>,
    maneuver: &str,
    t: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyDict>, f64)> {
    let m = maneuver_of(maneuver)?;
    let refs: Vec<_> = t.as_slice()?.iter().map(|&t| m.reference(t)).collect();
    let d = PyDict::new(py);
    for (name, axis, vel) in
        [("x", 0, false), ("y", 1, false), ("z", 2, false), ("vx", 0, true), ("vy", 1, true), ("vz", 2, true)]
    {
        let col = refs.iter().map(|r| if vel { r.velocity[axis] } else { r.position[axis] });
        d.set_item(name, PyArray1::from_iter(py, col))?;
    }
    Ok((d, m.duration))
}

/// Flies a maneuver with a baseline controller ("mim" or "scfm"). Returns the summary
/// (a dict) and, if `record`, the history: a dict of arrays with one entry per stroke
/// cycle (see `flapmav_env.flight` for the columns).
#[pyfunction]
#[pyo3(signature = (controller, maneuver, *, duration = None, params = None, gains_json = None, record = true))]
fn fly<'py>(
    py: Python<'py>,
    controller: &str,
    maneuver: &str,
    duration: Option<f64>,
    params: Option<&PyParams>,
    gains_json: Option<&str>,
    record: bool,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let p = params_or_default(params);
    p.validate().map_err(to_py)?;
    let cfg = flight_config_of(gains_json)?;
    let m = maneuver_of(maneuver)?;
    let until = duration.unwrap_or(m.duration);
    core::error::check_field("duration", until, core::Range::Positive, "s").map_err(to_py)?;
    let log = py
        .allow_threads(|| -> Result<_, core::Error> {
            let c = core::control::baseline(controller, &p, &cfg)?;
            let start = core::VehicleState::hovering(&p, core::trim(&p)?.k_op)?;
            core::flight::fly_from(&p, c.as_ref(), &m, &cfg.limits, start, until, &core::Disturbance::default(), record)
        })
        .map_err(to_py)?;
    let summary = match serde_json::to_value(&log.summary) {
        Ok(Value::Object(m)) => conv::to_py_dict(py, &m)?,
        _ => PyDict::new(py),
    };
    Ok((summary, history(py, &log.samples)?))
}

/// The flight history as columns.
fn history<'py>(py: Python<'py>, samples: &[core::flight::Sample]) -> PyResult<Bound<'py, PyDict>> {
    type Col = (&'static str, fn(&core::flight::Sample) -> f64);
    let columns: [Col; 32] = [
        ("t", |s| s.state.time),
        ("x", |s| s.state.position.x),
        ("y", |s| s.state.position.y),
        ("z", |s| s.state.position.z),
        ("x_ref", |s| s.reference.x),
        ("y_ref", |s| s.reference.y),
        ("z_ref", |s| s.reference.z),
        ("vx", |s| s.state.mean_velocity.x),
        ("vy", |s| s.state.mean_velocity.y),
        ("vz", |s| s.state.mean_velocity.z),
        ("roll", |s| s.state.roll_pitch_yaw()[0]),
        ("pitch", |s| s.state.roll_pitch_yaw()[1]),
        ("yaw", |s| s.state.roll_pitch_yaw()[2]),
        ("rate_x", |s| s.state.rates.x),
        ("rate_y", |s| s.state.rates.y),
        ("rate_z", |s| s.state.rates.z),
        ("cmd_omega", |s| s.command.omega),
        ("cmd_bias", |s| s.command.bias),
        ("cmd_krot_r", |s| s.command.impedance[0].krot),
        ("cmd_krot_l", |s| s.command.impedance[1].krot),
        ("cmd_psi0_r", |s| s.command.impedance[0].psi0),
        ("cmd_psi0_l", |s| s.command.impedance[1].psi0),
        ("cmd_split_r", |s| s.command.split[0]),
        ("cmd_split_l", |s| s.command.split[1]),
        ("krot_r", |s| s.state.wings[0].krot()),
        ("krot_l", |s| s.state.wings[1].krot()),
        ("psi0_r", |s| s.state.wings[0].psi0),
        ("psi0_l", |s| s.state.wings[1].psi0),
        ("bias", |s| s.state.bias),
        ("energy", |s| s.state.energy.total()),
        ("energy_stroke", |s| s.state.energy.stroke),
        ("energy_impedance", |s| s.state.energy.impedance),
    ];
    let d = PyDict::new(py);
    for (name, get) in columns {
        d.set_item(name, PyArray1::from_iter(py, samples.iter().map(get)))?;
    }
    Ok(d)
}

/// The fields of a step's info, in the column order of `BatchEnv.step`'s info array.
const INFO_FIELDS: [&str; 11] = [
    "reward_alive",
    "reward_position",
    "reward_velocity",
    "reward_energy",
    "energy_J",
    "tracking_error_m",
    "time_s",
    "lost_control",
    "episode_energy_J",
    "episode_steps",
    "episode_rms_error_m",
];

fn info_row(i: &core::env::StepInfo) -> [f64; 11] {
    [
        i.reward_alive,
        i.reward_position,
        i.reward_velocity,
        i.reward_energy,
        i.energy,
        i.tracking_error,
        i.time,
        f64::from(u8::from(i.lost_control)),
        i.episode_energy,
        i.episode_steps as f64,
        i.episode_rms_error,
    ]
}

/// N vehicles as reinforcement-learning environments, stepped together in Rust (see
/// `flapmav_env.envs` for the Gymnasium classes built on it). Every method writes into
/// numpy arrays that the caller preallocated.
#[pyclass(module = "flapmav_env._core", name = "BatchEnv")]
pub struct PyBatchEnv {
    inner: core::env::BatchEnv,
    infos: Vec<core::env::StepInfo>,
    /// The baselines, built on first use.
    baselines: std::collections::HashMap<String, Box<dyn core::control::Controller>>,
}

#[pymethods]
impl PyBatchEnv {
    #[new]
    #[pyo3(signature = (num_envs, config_json, *, params = None, gains_json = None, autoreset = "next_step"))]
    fn new(
        num_envs: usize,
        config_json: &str,
        params: Option<&PyParams>,
        gains_json: Option<&str>,
        autoreset: &str,
    ) -> PyResult<Self> {
        let cfg: core::env::EnvConfig =
            serde_json::from_str(config_json).map_err(|e| PyValueError::new_err(format!("env config: {e}")))?;
        let autoreset = match autoreset {
            "disabled" => core::env::Autoreset::Disabled,
            "next_step" => core::env::Autoreset::NextStep,
            "same_step" => core::env::Autoreset::SameStep,
            other => {
                return Err(PyValueError::new_err(format!(
                    "autoreset = {other:?} is not one of \"disabled\", \"next_step\", \"same_step\""
                )))
            }
        };
        let inner = core::env::BatchEnv::new(
            params_or_default(params),
            flight_config_of(gains_json)?,
            cfg,
            num_envs,
            autoreset,
        )
        .map_err(to_py)?;
        Ok(PyBatchEnv { infos: vec![core::env::StepInfo::default(); num_envs], inner, baselines: Default::default() })
    }

    /// Number of sub-environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Length of an action.
    #[getter]
    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }

    /// Length of an observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        core::env::OBS_DIM
    }

    /// The hover stiffness k_op that log10(k_rot) observations are relative to (N*m/rad).
    #[getter]
    fn k_op(&self) -> f64 {
        self.inner.k_op()
    }

    /// The settings, as JSON.
    fn config_json(&self) -> String {
        serde_json::to_string(self.inner.config()).unwrap_or_default()
    }

    /// Episode length of sub-environment `i` (s).
    fn duration(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.duration(i))
    }

    /// The vehicle state of sub-environment `i`, as JSON (it resumes bit for bit).
    fn state_json(&self, i: usize) -> PyResult<String> {
        self.check_index(i)?;
        Ok(serde_json::to_string(self.inner.state(i)).unwrap_or_default())
    }

    /// Resets every sub-environment (seeds: one int or None each) into `obs` (n x obs_dim).
    fn reset(&mut self, py: Python<'_>, seeds: Vec<Option<u64>>, mut obs: PyReadwriteArray2<'_, f32>) -> PyResult<()> {
        let obs = obs.as_slice_mut()?;
        py.allow_threads(|| self.inner.reset(&seeds, obs)).map_err(to_py)
    }

    /// Resets sub-environment `i` into `obs` (obs_dim values).
    #[pyo3(signature = (i, seed, obs))]
    fn reset_one(&mut self, i: usize, seed: Option<u64>, mut obs: PyReadwriteArray1<'_, f32>) -> PyResult<()> {
        self.check_index(i)?;
        let obs = obs.as_slice_mut()?;
        if obs.len() != core::env::OBS_DIM {
            return Err(PyValueError::new_err(format!("obs must hold {} values", core::env::OBS_DIM)));
        }
        self.inner.reset_one(i, seed, obs);
        Ok(())
    }

    /// Steps every sub-environment, with the GIL released, writing observations, rewards,
    /// flags, infos (n x len(INFO_FIELDS)) and SAME_STEP final observations in place.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, obs, reward, terminated, truncated, info, final_obs, threads = 0))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut info: PyReadwriteArray2<'_, f64>,
        mut final_obs: PyReadwriteArray2<'_, f32>,
        threads: usize,
    ) -> PyResult<()> {
        let actions = actions.as_slice()?;
        let info_out = info.as_slice_mut()?;
        if info_out.len() != self.inner.len() * INFO_FIELDS.len() {
            return Err(PyValueError::new_err(format!("info must be {} x {}", self.inner.len(), INFO_FIELDS.len())));
        }
        let out = core::env::StepOut {
            obs: obs.as_slice_mut()?,
            reward: reward.as_slice_mut()?,
            terminated: terminated.as_slice_mut()?,
            truncated: truncated.as_slice_mut()?,
            info: &mut self.infos,
            final_obs: final_obs.as_slice_mut()?,
        };
        let inner = &mut self.inner;
        py.allow_threads(|| inner.step(actions, out, threads)).map_err(to_py)?;
        for (row, i) in info_out.chunks_mut(INFO_FIELDS.len()).zip(&self.infos) {
            row.copy_from_slice(&info_row(i));
        }
        Ok(())
    }

    /// The actions (n x action_dim) that the baseline `controller` ("mim" or "scfm") takes on
    /// `obs`: the hand-tuned controllers, acting through the same environment.
    fn baseline_actions(
        &mut self,
        controller: &str,
        obs: PyReadonlyArray2<'_, f32>,
        mut actions: PyReadwriteArray2<'_, f32>,
    ) -> PyResult<()> {
        if !self.baselines.contains_key(controller) {
            let e = &self.inner;
            let c = core::control::baseline_trimmed(controller, e.params(), e.flight(), e.k_op()).map_err(to_py)?;
            self.baselines.insert(controller.to_owned(), c);
        }
        let c = &self.baselines[controller];
        let (obs, actions) = (obs.as_slice()?, actions.as_slice_mut()?);
        if obs.len() % core::env::OBS_DIM != 0
            || actions.len() != obs.len() / core::env::OBS_DIM * self.inner.action_dim()
        {
            return Err(PyValueError::new_err("obs and actions must have matching rows"));
        }
        self.inner.baseline_actions(c.as_ref(), obs, actions);
        Ok(())
    }
}

impl PyBatchEnv {
    fn check_index(&self, i: usize) -> PyResult<()> {
        if i < self.inner.len() {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!("i = {i} is outside the allowed range [0, {})", self.inner.len())))
        }
    }
}

/// The hovering start state of MODEL.md §7 as a flat array (see `VehicleState::to_array`).
#[pyfunction]
#[pyo3(signature = (params = None))]
fn hover_state<'py>(py: Python<'py>, params: Option<&PyParams>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = params_or_default(params);
    let s = py.allow_threads(|| core::VehicleState::hovering(&p, core::trim(&p)?.k_op)).map_err(to_py)?;
    Ok(PyArray1::from_slice(py, &s.to_array()))
}

/// Steps every row of `states` (n x 24, in place) by `cycles` stroke cycles of one fixed
/// command, with the GIL released, over `threads` threads (0: all cores), by the lane
/// stepper (with `plain`, by the plain one). Returns the wall time of the stepping alone
/// (s), for throughput benchmarks.
#[pyfunction]
#[pyo3(signature = (states, *, krot, psi0, omega, split, bias, cycles, threads = 0, params = None, plain = false))]
#[allow(clippy::too_many_arguments)]
fn step_vehicles(
    py: Python<'_>,
    mut states: PyReadwriteArray2<'_, f64>,
    krot: f64,
    psi0: f64,
    omega: f64,
    split: f64,
    bias: f64,
    cycles: u32,
    threads: usize,
    params: Option<&PyParams>,
    plain: bool,
) -> PyResult<f64> {
    let p = params_or_default(params);
    let stepper = if plain { core::vehicle::Stepper::Plain } else { core::vehicle::Stepper::Lanes };
    let flat = states.as_slice_mut()?;
    let n = core::vehicle::STATE_LEN;
    if flat.len() % n != 0 {
        return Err(PyValueError::new_err(format!("states must have {n} columns")));
    }
    let mut vehicles: Vec<core::VehicleState> = flat
        .chunks(n)
        .map(|row| core::VehicleState::from_array(row.try_into().expect("rows have STATE_LEN values"), 0.0))
        .collect();
    let cmd = core::CycleCommand::symmetric(krot, psi0, omega, split, bias);
    let elapsed = py
        .allow_threads(|| {
            let t0 = std::time::Instant::now();
            core::vehicle::step_batch(&p, &mut vehicles, &cmd, cycles, threads, stepper)
                .map(|()| t0.elapsed().as_secs_f64())
        })
        .map_err(to_py)?;
    for (row, v) in flat.chunks_mut(n).zip(&vehicles) {
        row.copy_from_slice(&v.to_array());
    }
    Ok(elapsed)
}

/// The measured peak double-precision rate of this CPU (GFLOP/s) on `threads` threads (0:
/// all cores), from a kernel of fused multiply-adds run for about `seconds` (see
/// `flapmav_core::machine`).
#[pyfunction]
#[pyo3(signature = (threads = 0, seconds = 1.0))]
fn peak_gflops(py: Python<'_>, threads: usize, seconds: f64) -> PyResult<f64> {
    core::error::check_field("seconds", seconds, core::Range::Positive, "s").map_err(to_py)?;
    Ok(py.allow_threads(|| core::machine::peak_gflops(threads, seconds)))
}

/// The build of the vectorised kernels that this CPU runs: "avx512", "avx2" or "portable".
#[pyfunction]
fn instruction_set() -> &'static str {
    core::machine::Build::detect().name()
}

/// The default environment settings, as JSON.
#[pyfunction]
fn default_env_config_json() -> String {
    serde_json::to_string(&core::env::EnvConfig::default()).unwrap_or_default()
}

/// Solves the hover trim k_op (MODEL.md §5).
#[pyfunction]
#[pyo3(signature = (params = None))]
fn trim(py: Python<'_>, params: Option<&PyParams>) -> PyResult<PyTrim> {
    let p = params_or_default(params);
    py.allow_threads(|| core::trim(&p)).map(PyTrim).map_err(to_py)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<PyStrokeAverages>()?;
    m.add_class::<PyTrim>()?;
    m.add_function(wrap_pyfunction!(stroke_average, m)?)?;
    m.add_function(wrap_pyfunction!(stroke_average_batch, m)?)?;
    m.add_function(wrap_pyfunction!(trim, m)?)?;
    m.add_function(wrap_pyfunction!(fly, m)?)?;
    m.add_function(wrap_pyfunction!(maneuver_reference, m)?)?;
    m.add_function(wrap_pyfunction!(default_flight_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(load_flight_config_json, m)?)?;
    m.add("MANEUVERS", core::maneuver::MANEUVERS.to_vec())?;
    m.add_class::<PyBatchEnv>()?;
    m.add_function(wrap_pyfunction!(default_env_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(hover_state, m)?)?;
    m.add_function(wrap_pyfunction!(step_vehicles, m)?)?;
    m.add_function(wrap_pyfunction!(peak_gflops, m)?)?;
    m.add_function(wrap_pyfunction!(instruction_set, m)?)?;
    m.add("FLOP_PER_SUBSTEP", core::vehicle::FLOP_PER_SUBSTEP)?;
    m.add("SIN_COS_PER_SUBSTEP", core::vehicle::SIN_COS_PER_SUBSTEP)?;
    m.add("EXP_PER_SUBSTEP", core::vehicle::EXP_PER_SUBSTEP)?;
    m.add("INFO_FIELDS", INFO_FIELDS.to_vec())?;
    m.add("OBS_DIM", core::env::OBS_DIM)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
