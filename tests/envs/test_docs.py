"""The environments' docs tables (flapmav_env.envs.docs), made from the core's layouts and tables."""

import flapmav_env as fm


def test_the_docstring_tables_are_made_from_the_core_layouts():
    import flapmav_env.envs as envs

    for name, table in envs.docstring_tables().items():
        assert table in envs.__doc__, f"paste envs.docstring_tables()[{name!r}] into the module docstring:\n{table}"
    obs = envs.observation_table()
    assert all(f["name"] in obs for f in fm._core.OBS_FIELDS)
    assert all(f["name"] in envs.arguments_table() for f in fm.EnvConfig.fields())
