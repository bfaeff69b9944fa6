"""The configs (flapmav_env.envs.config): EnvConfig and FlightConfig from the core's tables, the
renamed environment arguments, and the docs tables."""

import warnings

import pytest

from flapmav_env import _core
from flapmav_env.envs.config import (
    RENAMED_ENV_ARGUMENTS,
    EnvConfig,
    FlightConfig,
    default_env_config,
    default_flight_config,
    env_config,
    flight_config,
    rst_table,
)


def test_env_defaults_and_docs_come_from_the_core_table():
    fields = EnvConfig.fields()
    assert [f["name"] for f in fields] == list(default_env_config())
    for f in fields:
        assert f["doc"] and f["unit"] and f["range"], f
        assert getattr(EnvConfig(), f["name"]) == f["default"]
    assert EnvConfig(w_energy=0.1).replace(w_alive=3.0).to_dict() == {
        **default_env_config(),
        "w_energy": 0.1,
        "w_alive": 3.0,
    }


@pytest.mark.parametrize(
    "settings, error, needle",
    [
        (dict(wind=1.0), ValueError, 'unknown environment argument "wind"'),
        (dict(preview_s=[0.1, float("nan"), 1.0]), ValueError, "preview_s = NaN is not a finite number"),
        (dict(w_alive=float("inf")), ValueError, "w_alive = inf is outside the allowed range [0, inf)"),
        (dict(init_pitch=-0.1), ValueError, "init_pitch = -0.1 rad"),
        (dict(cycles_per_step=object()), TypeError, "cycles_per_step: expected a number"),
    ],
)
def test_bad_settings_are_refused_by_name(settings, error, needle):
    with pytest.raises(error) as e:
        EnvConfig(**settings)
    assert needle in str(e.value)


def test_renamed_arguments_still_work_with_a_warning():
    assert set(RENAMED_ENV_ARGUMENTS.values()) <= set(default_env_config())
    for old, new in RENAMED_ENV_ARGUMENTS.items():
        value = 1.5 if new == "duration_s" else 1e-3
        with pytest.warns(DeprecationWarning, match=new):
            assert getattr(env_config(**{old: value}), new) == value
    with warnings.catch_warnings(), pytest.raises(ValueError, match="not both"):
        warnings.simplefilter("ignore")
        env_config(duration=1.0, duration_s=2.0)


def test_flight_config_from_a_dict_a_file_or_the_default(tmp_path):
    d = default_flight_config()
    assert list(d) == ["pitch", "steer", "mim", "scfm", "limits"]
    assert flight_config(None) is None and flight_config(d) == FlightConfig()
    d["limits"]["max_tilt"] = 0.5
    assert flight_config(d).to_dict()["limits"]["max_tilt"] == 0.5
    assert flight_config(FlightConfig(limits=d["limits"])) == flight_config(d)
    path = tmp_path / "gains.toml"
    path.write_text(
        "\n".join(
            f"[{section}]\n" + "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in fields.items())
            for section, fields in d.items()
        )
    )
    assert flight_config(path) == flight_config(d)
    # A partial dict sets what it names over the shipped config (a training config's
    # [env.gains.steer]); FlightConfig's own constructor needs whole sections.
    partial = flight_config({"steer": {"mim_roll_dk": 5.0}}).to_dict()
    shipped = default_flight_config()
    assert partial["steer"] == shipped["steer"] | {"mim_roll_dk": 5.0}
    assert {k: v for k, v in partial.items() if k != "steer"} == {k: v for k, v in shipped.items() if k != "steer"}
    with pytest.raises(ValueError, match="missing field `deadband`"):
        FlightConfig(steer={"mim_roll_dk": 5.0})
    with pytest.raises(ValueError, match=r"unknown key steer.'roll'"):
        flight_config({"steer": {"roll": 5.0}})
    with pytest.raises(ValueError, match="unknown field `wind`"):
        FlightConfig(wind={})
    bad = default_flight_config()
    bad["scfm"]["split_min"] = 0.7
    with pytest.raises(ValueError, match="split_min"):
        flight_config(bad)


def test_rst_tables_wrap_the_last_column_onto_continuation_lines():
    text = rst_table(("a", "meaning"), [("x", "one two three four"), ("yy", "five")], wrap=9)
    assert text.splitlines() == [
        "==  =======",
        "a   meaning",
        "==  =======",
        "x   one two",
        "    three",
        "    four",
        "yy  five",
        "==  =======",
    ]


def test_the_deprecated_names_are_the_cores():
    assert RENAMED_ENV_ARGUMENTS == dict(_core.DEPRECATED_ENV_NAMES)
