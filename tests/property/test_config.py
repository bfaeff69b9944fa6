"""Property tests of the configs (flapmav_env.envs.config): every field of Params, EnvConfig and
FlightConfig (read from the classes, so that a new field is covered without a change
here) with hostile values, and the config files (TOML and JSON, for Params.from_file,
FlightConfig.from_file, train_config): unknown keys, wrong types, truncated bytes."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from flapmav_env import _core
from flapmav_env.envs.config import EnvConfig, FlightConfig, Params, env_config, flight_config
from flapmav_env.learn.config import TRAIN_DEFAULTS, TRAIN_KEYS, train_config
from flapmav_env.learn.learners import LEARNERS

from .conftest import counted
from .strategies import assert_finite, attempt, hostile, same_value

ROOT = Path(__file__).resolve().parents[2]
PARAM_FIELDS = [f["name"] for f in Params.fields()]
ENV_FIELDS = [f["name"] for f in EnvConfig.fields()]
FLIGHT_DEFAULTS = FlightConfig().to_dict()
FLIGHT_FIELDS = [(s, k) for s, entries in FLIGHT_DEFAULTS.items() for k in entries]
FLIGHT_TOML = (ROOT / "rust" / "flapmav-core" / "config" / "flight.toml").read_text()
HOVER_TOML = (ROOT / "training" / "configs" / "hover.toml").read_text()

# What a stroke average or trim may cost at most here: a vehicle with a million substeps a
# cycle is valid (see test_params_bounds_the_cost_of_a_cycle) but would take minutes.
CHEAP = {"substeps_per_cycle": 400, "warmup_cycles": 40}


def _params(**fields):
    """A vehicle from its fields as the envs make it (``params={...}``)."""
    return Params(**fields)


def cheap(p: Params) -> bool:
    return all(getattr(p, k) <= v for k, v in CHEAP.items())


@given(name=st.sampled_from(PARAM_FIELDS), value=hostile)
@example(name="rho", value=math.nan)
@example(name="substeps_per_cycle", value=7.5)
@example(name="airflow", value=None)
@example(name="airflow", value="a\nb")  # echoed raw by the core: see test_strings_with_newlines
@counted("config.Params")
def test_params_fields(name, value):
    ok, p = attempt(_params, names=(name,), **{name: value})
    if not ok:
        return
    assert same_value(value, getattr(p, name)), f"{name} = {value!r} was stored as {getattr(p, name)!r}"
    assert Params(**p.to_dict()).to_dict() == p.to_dict()
    ok, q = attempt(Params().replace, names=(name,), **{name: value})
    assert ok and q.to_dict() == p.to_dict()
    if cheap(p):
        ok, t = attempt(_core.trim, p)
        if ok:
            assert_finite(t, "trim")
            ok, avg = attempt(_core.stroke_average, t.k_op, 0.0, params=p)
            if ok:
                assert_finite(avg, "stroke_average")


@given(name=st.sampled_from(ENV_FIELDS), value=hostile)
@example(name="cycles_per_step", value=0)
@example(name="preview_s", value=[math.nan, 0.1, 0.2])
@example(name="duration_s", value=math.inf)
@example(name="actuation", value="\n")  # a message of two lines before
@counted("config.EnvConfig")
def test_env_config_fields(name, value):
    ok, c = attempt(env_config, names=(name,), **{name: value})
    if not ok:
        return
    assert same_value(value, getattr(c, name)), f"{name} = {value!r} was stored as {getattr(c, name)!r}"
    assert EnvConfig(**c.to_dict()).to_dict() == c.to_dict()


@given(field=st.sampled_from(FLIGHT_FIELDS), value=hostile)
@example(field=("limits", "max_tilt"), value=math.nan)
@example(field=("mim", "lift"), value=[1.0, 2.0])
@example(field=("limits", "error_box_m"), value=[math.inf, 1.0, 1.0])
@counted("config.FlightConfig")
def test_flight_config_fields(field, value):
    section, key = field
    settings = {s: dict(e) for s, e in FLIGHT_DEFAULTS.items()}
    settings[section][key] = value
    ok, c = attempt(flight_config, settings, names=(key, section))
    if ok:
        assert same_value(value, c.to_dict()[section][key])


NAMES = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)


@given(section=st.sampled_from(sorted(FLIGHT_DEFAULTS)), value=hostile, extra=NAMES)
@example(section="limits", value=5e-324, extra="kp")
@counted("config.flight_config")
def test_flight_config_sections_and_unknown_keys(section, value, extra):
    settings = {s: dict(e) for s, e in FLIGHT_DEFAULTS.items()}
    settings[section] = value
    ok, _ = attempt(flight_config, settings, names=(section, *FLIGHT_DEFAULTS[section]))
    # Accepted: the shipped section, or a part of it (a dict's sections merge over the shipped ones).
    partial = isinstance(value, dict) and set(value) <= set(FLIGHT_DEFAULTS[section])
    assert not ok or partial or same_value(value, FLIGHT_DEFAULTS[section])
    if extra not in FLIGHT_DEFAULTS[section]:
        settings[section] = {**FLIGHT_DEFAULTS[section], extra: 1.0}
        ok, _ = attempt(flight_config, settings, names=(extra,))
        assert not ok, f"the unknown key {section}.{extra} was accepted"
    if extra not in FLIGHT_DEFAULTS:
        ok, _ = attempt(flight_config, {**FLIGHT_DEFAULTS, extra: {}}, names=(extra,))
        assert not ok, f"the unknown section {extra} was accepted"


@given(section=st.sampled_from(sorted(FLIGHT_DEFAULTS)), value=st.one_of(st.text(max_size=3), st.none(), st.floats()))
@example(section="limits", value=5e-324)
@counted("config.FlightConfig")
def test_flight_config_type_errors_name_the_setting(section, value):
    attempt(FlightConfig, names=(section,), **{**FLIGHT_DEFAULTS, section: value})


@given(extra=NAMES, value=hostile)
@counted("config.Params")
def test_unknown_settings_are_refused(extra, value):
    if extra not in PARAM_FIELDS:
        ok, _ = attempt(Params, names=(extra,), **{extra: value})
        assert not ok
    if extra not in ENV_FIELDS and extra not in dict(_core.DEPRECATED_ENV_NAMES):
        ok, _ = attempt(env_config, names=(extra,), **{extra: value})
        assert not ok


@given(
    which=st.sampled_from([("Params", "airflow"), ("EnvConfig", "task"), ("EnvConfig", "actuation")]),
    text=st.sampled_from(["a\nb", "\n", "x\r\ny"]),
)
@example(which=("EnvConfig", "actuation"), text="\n")
@counted("config.Params")
def test_strings_with_newlines(which, text):
    cls, name = which
    attempt(Params if cls == "Params" else EnvConfig, names=(name,), **{name: text})


@given(which=st.sampled_from(["Params", "EnvConfig", "FlightConfig"]), value=st.sampled_from([2**64, 2**70, -(2**65)]))
@example(which="Params", value=2**70)
@counted("config.Params")
def test_ints_beyond_64_bits(which, value):
    if which == "Params":
        attempt(Params, names=("rho",), rho=value)
    elif which == "EnvConfig":
        attempt(EnvConfig, names=("w_alive",), w_alive=value)
    else:
        attempt(FlightConfig, names=("kp", "pitch"), pitch={**FLIGHT_DEFAULTS["pitch"], "kp": value})


@given(
    setting=st.sampled_from(
        [("Params", "substeps_per_cycle"), ("Params", "warmup_cycles"), ("EnvConfig", "cycles_per_step")]
    )
)
@example(setting=("Params", "substeps_per_cycle"))
@counted("config.Params")
def test_params_bounds_the_cost_of_a_cycle(setting):
    cls, name = setting
    ok, _ = attempt(Params if cls == "Params" else EnvConfig, names=(name,), **{name: 2**32 - 1})
    assert not ok, f"{cls}({name}=4294967295) was accepted: a cycle would take hours"


# --- config files ------------------------------------------------------------------


def _params_toml() -> str:
    return "".join(f"{k} = {json.dumps(v)}\n" for k, v in Params().to_dict().items())


def _params_json() -> str:
    return json.dumps(Params().to_dict(), indent=1)


def _check_loader(load, path, text_or_bytes):
    data = text_or_bytes.encode() if isinstance(text_or_bytes, str) else text_or_bytes
    path.write_bytes(data)
    return attempt(load, path, errors=(ValueError, TypeError, OSError))


LOADERS = {
    "Params.from_file.toml": (Params.from_file, "p.toml", _params_toml),
    "Params.from_file.json": (Params.from_file, "p.json", _params_json),
    "FlightConfig.from_file": (FlightConfig.from_file, "flight.toml", lambda: FLIGHT_TOML),
    "flight_config": (flight_config, "flight.toml", lambda: FLIGHT_TOML),
    "train_config": (train_config, "ppo.toml", lambda: HOVER_TOML),
}
LOADERS["maneuver_reference"] = (
    lambda p: _core.maneuver_reference(str(p), np.zeros(1)),
    "path.toml",
    lambda: "[[waypoint]]\nt = 1.5\nx = 0.3\nz = 0.4\n",
)
# The core's loaders, whose parse errors once spanned several lines (a regression test below).
CORE_TOML = {"Params.from_file.toml", "FlightConfig.from_file", "maneuver_reference"}


@given(loader=st.sampled_from(sorted(set(LOADERS) - CORE_TOML)), cut=st.floats(0, 1), junk=st.binary(max_size=12))
@example(loader="train_config", cut=0.5, junk=b"")
@example(loader="train_config", cut=1.0, junk=b"\xff\xfe")
@example(loader="flight_config", cut=0.31, junk=b"")
@counted("config.files")
def test_truncated_config_files(tmp_path_factory, loader, cut, junk):
    load, name, text = LOADERS[loader]
    data = text().encode()
    ok, result = _check_loader(load, tmp_path_factory.mktemp("cfg") / name, data[: int(len(data) * cut)] + junk)
    if ok and isinstance(result, dict):
        assert isinstance(result["env_id"], str) and isinstance(result["env"], dict)


@given(loader=st.sampled_from(sorted(CORE_TOML)), cut=st.floats(0, 1))
@example(loader="Params.from_file.toml", cut=0.013)
@counted("config.files")
def test_truncated_core_toml_files(tmp_path_factory, loader, cut):
    load, name, text = LOADERS[loader]
    data = text().encode()
    _check_loader(load, tmp_path_factory.mktemp("cfg") / name, data[: max(1, int(len(data) * cut))])


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        keys = {
            "".join(c for c in str(k) if c.isascii() and c.isalnum()) or f"k{i}": x
            for i, (k, x) in enumerate(v.items())
        }
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in keys.items()) + " }"
    if v is None:
        return '"none"'
    if isinstance(v, int):
        return str(v)
    return json.dumps(
        "".join(c for c in str(v) if c.isascii() and c.isalnum())
    )  # valid TOML: syntax errors are tested above


@given(
    name=st.one_of(st.sampled_from(PARAM_FIELDS), st.text(alphabet="abcdefgh_", min_size=1, max_size=8)),
    value=hostile,
    as_json=st.booleans(),
)
@example(name="rho", value=math.nan, as_json=False)
@example(name="unknown_key", value=1.0, as_json=True)
@counted("config.files")
def test_params_files_with_any_key_and_value(tmp_path_factory, name, value, as_json):
    if isinstance(value, (bytes, complex, object)) and not isinstance(value, (int, float, str, list, dict, type(None))):
        value = str(value)
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 2**63:
        value = float(value)
    path = tmp_path_factory.mktemp("cfg") / ("p.json" if as_json else "p.toml")
    text = json.dumps({name: value}) if as_json else f"{name} = {_toml_value(value)}\n"
    ok, p = _check_loader(Params.from_file, path, text)
    if ok:
        assert name in PARAM_FIELDS, f"the unknown key {name!r} was accepted"
        assert_finite({k: v for k, v in p.to_dict().items()}, "Params")


@given(
    key=st.one_of(
        st.sampled_from(["env_id", "total_timesteps", "num_envs", "checkpoint_every", "env", "ppo", "normalize"]),
        st.text(alphabet="abcxyz_", min_size=1, max_size=6),
    ),
    value=hostile,
    override=st.one_of(
        st.none(),
        st.text(max_size=20),
        st.sampled_from(
            [
                "env_id.x=1",
                "ppo.n_steps=",
                "ppo.lr=nan",
                "=1",
                "a..b=1",
                "env=5",
                "num_envs=-3",
                "num_envs=2.5",
                'total_timesteps="x"',
            ]
        ),
    ),
)
@example(key="env", value=5, override=None)
@example(key="num_envs", value="16", override=None)
@example(key="total_timestep", value=1000, override=None)
@example(key="env_id", value="FlapMAV-Hover-v4", override="env_id.x=1")
@example(key="env_id", value="FlapMAV-Hover-v4", override="ppo.n_steps=")
@counted("config.ppo_config")
def test_ppo_config_keys_types_and_overrides(tmp_path_factory, key, value, override):
    if not isinstance(value, (int, float, str, list, dict, bool)) or (isinstance(value, int) and abs(value) >= 2**63):
        value = str(value)
    base = tomllib.loads(HOVER_TOML)
    base[key] = value
    text = "".join(f"{k} = {_toml_value(v)}\n" for k, v in base.items() if not isinstance(v, dict))
    text += "".join(f"{k} = {_toml_value(v)}\n" for k, v in base.items() if isinstance(v, dict))
    path = tmp_path_factory.mktemp("cfg") / "ppo.toml"
    path.write_text(text)
    ok, cfg = attempt(train_config, path, [] if override is None else [override])
    if not ok:
        return
    assert set(cfg) <= set(TRAIN_KEYS), f"unknown keys accepted: {sorted(cfg)}"
    assert isinstance(cfg["env_id"], str) and cfg["algo"] in LEARNERS
    for k in ("total_timesteps", "num_envs", "checkpoint_every", "max_wall_s"):
        low = 0 if k in ("total_timesteps", "max_wall_s") else 1
        assert isinstance(cfg[k], int) and not isinstance(cfg[k], bool) and cfg[k] >= low, f"{k} = {cfg[k]!r}"
    for k, default in TRAIN_DEFAULTS.items():
        if isinstance(default, dict):
            assert isinstance(cfg[k], dict), f"{k} = {cfg[k]!r}"
    assert set(cfg["eval"]) == set(TRAIN_DEFAULTS["eval"]) and isinstance(cfg["eval"]["stop_at_mim"], bool)
