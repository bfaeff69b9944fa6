"""Tests of the commands, flapmav_env.cli: one file per subcommand module."""
