"""The ``flapmav`` command itself (flapmav_env.cli: build_parser, main): entry points and help."""

import subprocess
import sys

import pytest


def test_python_m_and_console_script_agree(cli):
    import shutil

    exe = shutil.which("flapmav") or str(__import__("pathlib").Path(sys.executable).with_name("flapmav"))
    a = subprocess.run([exe, "trim", "--json"], capture_output=True, text=True, check=True).stdout
    assert a == cli("trim", "--json").stdout


def test_the_parser_has_every_subcommand():
    from flapmav_env.cli import build_parser

    parser = build_parser()
    for name in ("forces", "trim", "sweep", "fly", "replay", "bench", "bench-throughput", "evaluate"):
        assert f"\n    {name}" in parser.format_help()
        with pytest.raises(SystemExit) as e:
            parser.parse_args([name, "--help"])
        assert e.value.code == 0


def test_main_in_process_returns_0_or_2_with_one_line(capsys, tmp_path):
    from flapmav_env.cli import main

    assert main(["trim", "--json"]) == 0
    assert '"k_op"' in capsys.readouterr().out
    assert main(["bench-throughput", "--out", str(tmp_path), "--max-batch", "0"]) == 2
    err = capsys.readouterr().err
    assert err == "flapmav bench-throughput: error: --max-batch = 0 is below the smallest batch, 1\n"


def test_python_m_flapmav_env_cli_is_the_command_too(cli):
    r = subprocess.run(
        [sys.executable, "-m", "flapmav_env.cli", "trim", "--json"], capture_output=True, text=True, check=True
    )
    assert r.stdout == cli("trim", "--json").stdout
