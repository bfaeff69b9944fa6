"""Property tests of the ``flapmav`` command line (flapmav_env.cli), in process through
``main(argv)``: the cheap subcommands (forces, trim, fly, sweep) run with any flag values,
and every subcommand's flags are parsed with any values. The property: exit status 0 with
finite output, or exit status 2 with one line on stderr (argparse style); never a
traceback."""

from __future__ import annotations

import contextlib
import io
import json

from hypothesis import example, given
from hypothesis import strategies as st

from flapmav_env.cli import build_parser, main
from flapmav_env.study.flight import CONTROLLERS, MANEUVERS

from .conftest import counted, scaled
from .strategies import assert_finite

number_text = st.one_of(
    st.sampled_from(
        [
            "nan",
            "NaN",
            "inf",
            "-inf",
            "+inf",
            "1e400",
            "-1e400",
            "5e-324",
            "1e-300",
            "1e308",
            "0",
            "-0",
            "",
            " ",
            "x",
            "1,5",
            "0x10",
            "1_0",
            "--",
        ]
    ),
    st.floats().map(repr),
    st.integers(-(2**70), 2**70).map(str),
    st.text(max_size=6),
)


def run(argv):
    """``main(argv)``: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as e:
            status = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    return status, out.getvalue(), err.getvalue()


def check(argv, json_out=False):
    status, out, err = run(argv)
    if status == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1, f"{argv}: stderr of {len(lines)} lines: {err!r}"
        assert "error" in lines[0]
    else:
        assert status == 0, f"{argv}: exit status {status}, stderr {err!r}"
        if json_out:
            assert_finite(json.loads(out), "stdout")
        assert not any(w in ("nan", "inf", "-inf") for w in out.lower().replace(",", " ").split()), f"{argv}: {out!r}"
    return status


FORCES_FLAGS = ["--krot", "--psi0-deg", "--bias-deg", "--amplitude-deg", "--frequency-hz", "--split"]


@given(flags=st.dictionaries(st.sampled_from(FORCES_FLAGS), number_text, max_size=3), as_json=st.booleans())
@example(flags={"--split": "1.2"}, as_json=False)
@example(flags={"--krot": "1e-300"}, as_json=True)
@example(flags={"--amplitude-deg": "89.9999", "--frequency-hz": "1e-300"}, as_json=True)
@counted("cli.forces")
def test_forces(flags, as_json):
    argv = ["forces"] + [f"{k}={v}" for k, v in flags.items()] + (["--json"] if as_json else [])
    check(argv, json_out=as_json)


@given(
    text=st.one_of(
        st.text(max_size=40),
        st.sampled_from(
            [
                "rho = nan\n",
                "rho = 1e400\n",
                "unknown = 1\n",
                'rho = "x"\n',
                "substeps_per_cycle = 1.5\n",
                "[rho]\n",
                "rho = 1.\n",
            ]
        ),
    ),
    ext=st.sampled_from([".toml", ".json", ".yaml", ""]),
)
@example(text="rho = 1.\n", ext=".toml")  # the core's two-line TOML error, joined into one
@example(text='{"rho": NaN}', ext=".json")
@counted("cli.trim")
def test_trim_with_any_config_file(tmp_path_factory, text, ext):
    path = tmp_path_factory.mktemp("cli") / f"c{ext}"
    path.write_text(text)
    s = check(["trim", "--config", str(path), "--json"], json_out=True)
    if text.strip() == "" and ext in (".toml", ".json"):
        assert s in (0, 2)


@given(
    controller=st.one_of(st.sampled_from(CONTROLLERS), st.text(max_size=4)),
    maneuver=st.one_of(st.sampled_from(MANEUVERS), st.text(max_size=6)),
    duration=st.one_of(st.sampled_from(["0.2", "0.4"]), number_text),
)
@example(controller="mim", maneuver="hover", duration="1e308")  # refused: over an hour
@example(controller="mim", maneuver="hover", duration="-1")
@example(controller="scfm", maneuver="nowhere.csv", duration="0.2")
@example(controller="mim", maneuver="hover", duration="--")  # argparse gave the command [] (a TypeError traceback)
@scaled(0.5)
@counted("cli.fly")
def test_fly(controller, maneuver, duration):
    try:
        d = float(duration)
    except ValueError:
        d = None
    if d is not None and 0.4 < d <= 3600:
        duration = "0.4"  # cheap
    check(
        ["fly", "--controller", controller, "--maneuver", maneuver, f"--duration={duration}", "--json"], json_out=True
    )


@given(
    flags=st.dictionaries(
        st.sampled_from(
            [
                "--log10-krot-min",
                "--log10-krot-max",
                "--psi0-max-deg",
                "--frequency-hz-min",
                "--frequency-hz-max",
                "--split-min",
                "--split-max",
            ]
        ),
        number_text,
        max_size=3,
    ),
    n=st.one_of(st.sampled_from(["2", "3", "1", "0", "-1", "x", "1e3", "100000000"]), number_text),
)
@example(flags={"--log10-krot-min": "1", "--log10-krot-max": "0"}, n="2")
@example(flags={"--split-min": "0", "--split-max": "1"}, n="2")
@example(flags={"--psi0-max-deg": "1e308"}, n="2")
@example(flags={"--log10-krot-min": "--"}, n="2")  # a TypeError traceback before
@scaled(0.3)
@counted("cli.sweep")
def test_sweep(tmp_path_factory, flags, n):
    try:
        if int(n) > 3:
            return  # a large grid is valid and slow
    except ValueError:
        pass
    if _stiff(flags):
        return  # the core's bug: see test_sweep_of_a_stiff_wing
    out = tmp_path_factory.mktemp("sweep")
    argv = [
        "sweep",
        "--out",
        str(out),
        "--quiet",
        f"--n-krot={n}",
        "--n-psi0=2",
        "--n-frequency=2",
        "--n-split=2",
        *[f"{k}={v}" for k, v in flags.items()],
    ]
    if check(argv) == 0:
        for f in out.rglob("*.csv"):
            text = f.read_text().lower()
            assert "nan" not in text.replace("nan_", "") and ",inf" not in text, f"{f.name} holds a non-finite value"


def _stiff(flags) -> bool:
    """Whether the grid reaches k_rot = 10**-0.5 N*m/rad, where the batch's stroke average diverges."""
    for k in ("--log10-krot-min", "--log10-krot-max"):
        try:
            if float(flags.get(k, "-3")) > -0.5:
                return True
        except ValueError:
            pass
    return False


@given(top=st.sampled_from(["0", "0.5", "1"]))
@example(top="0")
@counted("cli.sweep")
def test_sweep_of_a_stiff_wing(tmp_path_factory, top):
    out = tmp_path_factory.mktemp("sweep")
    status = check(
        [
            "sweep",
            "--out",
            str(out),
            "--quiet",
            "--n-krot=2",
            "--n-psi0=2",
            "--n-frequency=2",
            "--n-split=2",
            f"--log10-krot-max={top}",
        ]
    )
    if status == 0:
        assert "nan" not in (out / "sweep.csv").read_text().lower()


def _flags():
    """Every subcommand and its flags, from the parser itself."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {
        name: [o for a in p._actions for o in a.option_strings if o.startswith("--") and o not in ("--help",)]
        for name, p in sub.choices.items()
    }


FLAGS = _flags()


@given(command=st.sampled_from(sorted(FLAGS)), data=st.data())
@counted("cli.parser")
def test_every_subcommand_parses_any_flag_value(command, data):
    """Parsing only (no command runs): a bad value is exit status 2 and one line."""
    flags = data.draw(st.lists(st.sampled_from(FLAGS[command] or ["--x"]), max_size=3))
    argv = [command]
    for f in flags:
        argv += [f"{f}={data.draw(number_text)}"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            build_parser().parse_args(argv)
            status = 0
        except SystemExit as e:
            status = e.code
    if status != 0:
        assert status == 2 and len(err.getvalue().strip().splitlines()) == 1, (argv, status, err.getvalue())
