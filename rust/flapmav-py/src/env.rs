//! The RL batch: N vehicles as environments, its settings and its spaces.

use std::collections::HashMap;

use flapmav_core::control::{Controller, CONTROLLERS};
use flapmav_core::env::{
    Autoreset, BatchEnv, EnvConfig, StepInfo, StepOut, DEPRECATED_NAMES, ENV_VERSION, INFO_FIELDS, OBS_DIM, OBS_FIELDS,
    REWARD_TERMS,
};
use flapmav_core::task::{Task, TASKS};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::to_py;
use crate::flight::{or_default_flight, PyFlightConfig};
use crate::params::{or_default, PyParams};

/// The settings of an environment, with the core's field table (`EnvConfig.fields()`).
///
/// `EnvConfig(**overrides)` starts from the defaults; an unknown key, a wrong type or a
/// value out of range is refused by name.
#[pyclass(frozen, module = "flapmav_env._core", name = "EnvConfig")]
#[derive(Clone)]
pub struct PyEnvConfig(pub EnvConfig);

conv::table_class!(PyEnvConfig, EnvConfig, "EnvConfig", {});

/// N vehicles as reinforcement-learning environments, stepped together in Rust (see
/// `flapmav_env.envs` for the Gymnasium classes built on it). Every method writes into
/// numpy arrays that the caller preallocated.
#[pyclass(module = "flapmav_env._core", name = "BatchEnv")]
pub struct PyBatchEnv {
    inner: BatchEnv,
    infos: Vec<StepInfo>,
    /// The baselines, built on first use.
    baselines: HashMap<String, Box<dyn Controller>>,
}

#[pymethods]
impl PyBatchEnv {
    #[new]
    #[pyo3(signature = (num_envs, config, *, params, flight, autoreset))]
    fn new(
        num_envs: usize,
        config: &PyEnvConfig,
        params: Option<&PyParams>,
        flight: Option<&PyFlightConfig>,
        autoreset: &str,
    ) -> PyResult<Self> {
        let autoreset = Autoreset::from_name(autoreset).map_err(to_py)?;
        let inner = BatchEnv::new(or_default(params), or_default_flight(flight), config.0.clone(), num_envs, autoreset)
            .map_err(to_py)?;
        Ok(PyBatchEnv { infos: vec![StepInfo::default(); num_envs], inner, baselines: HashMap::new() })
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
        OBS_DIM
    }

    /// The hover stiffness k_op that log10(k_rot) observations are relative to (N*m/rad).
    #[getter]
    fn k_op(&self) -> f64 {
        self.inner.k_op()
    }

    /// The settings.
    #[getter]
    fn config(&self) -> PyEnvConfig {
        PyEnvConfig(self.inner.config().clone())
    }

    /// The action layout: per value its name, unit, doc, and the commanded `low`, `hover`
    /// and `high` that -1, 0 and +1 map onto.
    fn action_fields<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let (p, f) = (self.inner.params(), self.inner.flight());
        self.inner
            .config()
            .actuation
            .fields()
            .iter()
            .map(|a| {
                let (low, hover, high) = a.range(p, f, self.inner.k_op()).map_err(to_py)?;
                conv::py_dict!(py, "name" => a.name(), "unit" => a.unit(), "doc" => a.doc(), "low" => low, "hover" => hover, "high" => high)
            })
            .collect()
    }

    /// Episode length of sub-environment `i` (s).
    fn duration(&self, i: usize) -> PyResult<f64> {
        self.inner.duration(i).map_err(to_py)
    }

    /// The vehicle state of sub-environment `i`, as JSON (it resumes bit for bit).
    fn state_json(&self, i: usize) -> PyResult<String> {
        self.inner.state(i).map(|s| serde_json::to_string(s).unwrap_or_default()).map_err(to_py)
    }

    /// The model that sub-environment `i` flies in its episode (a draw of `randomize`, or the
    /// batch's own), as JSON.
    fn model_json(&self, i: usize) -> PyResult<String> {
        self.inner.model(i).map(|p| serde_json::to_string(p).unwrap_or_default()).map_err(to_py)
    }

    /// Resets every sub-environment (seeds: one int or None each) into `obs` (n x obs_dim).
    fn reset(&mut self, py: Python<'_>, seeds: Vec<Option<u64>>, obs: &Bound<'_, PyArray2<f32>>) -> PyResult<()> {
        let mut obs = conv::readwrite("obs", obs)?;
        let obs = obs.as_slice_mut()?;
        py.allow_threads(|| self.inner.reset(&seeds, obs)).map_err(to_py)
    }

    /// Resets sub-environment `i` into `obs` (obs_dim values).
    #[pyo3(signature = (i, seed, obs))]
    fn reset_one(&mut self, i: usize, seed: Option<u64>, obs: &Bound<'_, PyArray1<f32>>) -> PyResult<()> {
        self.inner.reset_one(i, seed, conv::readwrite("obs", obs)?.as_slice_mut()?).map_err(to_py)
    }

    /// Steps every sub-environment, with the GIL released, writing observations, rewards,
    /// flags, infos (n x len(INFO_FIELDS)) and SAME_STEP final observations in place.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, obs, reward, terminated, truncated, info, final_obs, threads = 0))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyArray2<f32>>,
        obs: &Bound<'_, PyArray2<f32>>,
        reward: &Bound<'_, PyArray1<f64>>,
        terminated: &Bound<'_, PyArray1<bool>>,
        truncated: &Bound<'_, PyArray1<bool>>,
        info: &Bound<'_, PyArray2<f64>>,
        final_obs: &Bound<'_, PyArray2<f32>>,
        threads: usize,
    ) -> PyResult<()> {
        let actions = conv::readonly("actions", actions)?;
        let (mut obs, mut final_obs) = (conv::readwrite("obs", obs)?, conv::readwrite("final_obs", final_obs)?);
        let (mut reward, mut info) = (conv::readwrite("reward", reward)?, conv::readwrite("info", info)?);
        let mut terminated = conv::readwrite("terminated", terminated)?;
        let mut truncated = conv::readwrite("truncated", truncated)?;
        let actions = actions.as_slice()?;
        let info_out = info.as_slice_mut()?;
        let out = StepOut {
            obs: obs.as_slice_mut()?,
            reward: reward.as_slice_mut()?,
            terminated: terminated.as_slice_mut()?,
            truncated: truncated.as_slice_mut()?,
            info: &mut self.infos,
            final_obs: final_obs.as_slice_mut()?,
        };
        let inner = &mut self.inner;
        py.allow_threads(|| inner.step(actions, out, threads)).map_err(to_py)?;
        StepInfo::write_rows(&self.infos, info_out).map_err(to_py)
    }

    /// The actions (n x action_dim) that the baseline `controller` (one of `CONTROLLERS`) takes
    /// on `obs`: the hand-tuned controllers, acting through the same environment.
    fn baseline_actions(
        &mut self,
        controller: &str,
        obs: &Bound<'_, PyArray2<f32>>,
        actions: &Bound<'_, PyArray2<f32>>,
    ) -> PyResult<()> {
        let (obs, mut actions) = (conv::readonly("obs", obs)?, conv::readwrite("actions", actions)?);
        if !self.baselines.contains_key(controller) {
            let c = self.inner.baseline(controller).map_err(to_py)?;
            self.baselines.insert(controller.to_owned(), c);
        }
        let c = &self.baselines[controller];
        self.inner.baseline_actions(c.as_ref(), obs.as_slice()?, actions.as_slice_mut()?).map_err(to_py)
    }
}

/// The info table: per field its name, unit, kind ("float", "bool" or "int"), whether it
/// describes the episode, and its doc.
fn info_fields(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    INFO_FIELDS
        .iter()
        .map(|f| {
            conv::py_dict!(py, "name" => f.name, "unit" => f.unit, "kind" => f.kind.name(), "episode" => f.episode,
                "doc" => f.doc)
        })
        .collect()
}

/// The task table: per task its name, the built-in maneuver it flies (None when it draws a
/// path per episode), its default duration (s; None likewise), its doc, and whether it draws
/// a new path every episode.
fn task_table(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    TASKS
        .iter()
        .map(|t| {
            conv::py_dict!(py, "name" => t.name, "maneuver" => t.maneuver_name(), "duration_s" => t.duration_s(),
                "doc" => t.doc, "random" => t.is_random())
        })
        .collect()
}

/// The reward's terms: per term its name (its key in `info`), the settings it reads, its
/// formula and its doc.
fn reward_terms(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    REWARD_TERMS
        .iter()
        .map(|t| {
            conv::py_dict!(py, "name" => t.name, "settings" => t.settings.to_vec(), "formula" => t.formula,
                "doc" => t.doc)
        })
        .collect()
}

/// Registers this domain's classes and constants.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyEnvConfig>()?;
    m.add_class::<PyBatchEnv>()?;
    m.add("TASKS", Task::NAMES.to_vec())?;
    m.add("TASK_TABLE", task_table(py)?)?;
    m.add("ENV_VERSION", ENV_VERSION)?;
    m.add("RANDOMIZABLE", flapmav_core::env::randomize::RANDOMIZABLE.to_vec())?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("OBS_FIELDS", conv::spans(py, &OBS_FIELDS)?)?;
    m.add("INFO_FIELDS", info_fields(py)?)?;
    m.add("REWARD_TERMS", reward_terms(py)?)?;
    m.add("AUTORESET_MODES", Autoreset::ALL.map(|(name, _)| name).to_vec())?;
    m.add("BASELINE_ACTUATION", CONTROLLERS.iter().map(|c| (c.name, c.actuation.name())).collect::<Vec<_>>())?;
    m.add("DEPRECATED_ENV_NAMES", DEPRECATED_NAMES.to_vec())?;
    Ok(())
}
