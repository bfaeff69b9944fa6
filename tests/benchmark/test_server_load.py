"""flapmav_env.benchmark.server_load: both modes are measured (finite rates, latencies in
order), tabled and written, and the server process it started is gone. Speed itself is
not tested."""

import math
import os

import pytest

pytest.importorskip("dm_env_rpc")

from flapmav_env.benchmark import server_load  # noqa: E402
from flapmav_env.cli import main  # noqa: E402


def test_both_modes_are_measured_tabled_and_written(tmp_path, capsys):
    assert (
        main(["bench-server", "--out", str(tmp_path), "--clients", "1", "2", "--vehicles", "4", "--steps", "30"]) == 0
    )
    text = (tmp_path / "server_load.md").read_text()
    assert "| remote | 2 | 4 | 30 |" in text and "| in process | 1 | 4 | 30 |" in text and "Machine:" in text
    assert "| no-op request | 1 | 0 | 30 | — |" in text and "| handling (no gRPC) | 1 | 4 | 30 |" in text
    rows = list(open(tmp_path / "server_load.csv"))
    assert rows[0].strip() == ",".join(server_load.COLUMNS) and len(rows) == 7
    for line in rows[2:]:
        cells = dict(zip(server_load.COLUMNS, line.strip().split(",")))
        assert float(cells["vehicle_steps_per_s"]) > 0 and 0 < float(cells["p50_ms"]) <= float(cells["p99_ms"])
        if cells["mode"] == "remote":
            assert math.isfinite(float(cells["overhead_p50_ms"])) and float(cells["share_of_in_process"]) > 0
        else:
            assert cells["overhead_p50_ms"] == ""


def test_the_server_is_stopped_by_its_id():
    with server_load.ServerProcess() as server:
        pid = server.process.pid
        assert server.process.poll() is None
    assert server.process.returncode == 0  # SIGTERM: a clean shutdown
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_bad_arguments_are_named(capsys):
    assert main(["bench-server", "--vehicles", "0"]) == 2
    assert "--vehicles = 0 is outside the allowed range [1, inf)" in capsys.readouterr().err
    assert main(["bench-server", "--task", "FlapMAV-Hover-v1"]) == 2
    assert "FlapMAV-Hover-v1" in capsys.readouterr().err
