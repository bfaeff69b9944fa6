"""DeepMind's dm_env_rpc compliance suite (``dm_env_rpc.v1.compliance``) against the
server: each of its five test classes, subclassed with this server's connection, settings
and specs, and run as it is. Every one of its tests must pass.

Needs the ``server`` extra; `make test` installs it."""

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")

from dm_env_rpc.v1 import compliance  # noqa: E402
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # noqa: E402

from flapmav_env.serving import wire  # noqa: E402
from flapmav_env.serving.server import serve  # noqa: E402
from tests.servers import connect, settings  # noqa: E402

VEHICLES = 2  # the suite tries every element of the action below min and above max


class _OnServer:
    """A server for the class, a fresh connection for each test."""

    @classmethod
    def setUpClass(cls):
        super().setUpClass()
        cls.server = serve("127.0.0.1:0")

    @classmethod
    def tearDownClass(cls):
        cls.server.stop(0)
        super().tearDownClass()

    def setUp(self):
        super().setUp()
        self._channel, self._connection = connect(self.server.address)

    def tearDown(self):
        try:
            super().tearDown()
        finally:
            self._connection.close()
            self._channel.close()

    @property
    def connection(self):
        return self._connection


class _WithWorld(_OnServer):
    """A world created on the test's connection, destroyed after it."""

    def setUp(self):
        super().setUp()
        self._world = self._connection.send(pb.CreateWorldRequest(settings=settings(num_envs=VEHICLES))).world_name

    @property
    def world_name(self):  # the world goes with its connection, which _OnServer closes
        return self._world


class TestCreateDestroyWorld(_OnServer, compliance.CreateDestroyWorld):
    @property
    def required_world_settings(self):
        return {}  # none: CreateWorld defaults the task and num_envs (one hovering vehicle)

    @property
    def invalid_world_settings(self):
        return {
            "w_energy": wire.pack(np.float64(-1.0)),  # outside [0, inf)
            "seed": wire.pack(np.int64(-1)),
            "autoreset_mode": wire.pack(np.str_("sometimes")),
            "no_such_argument": wire.pack(np.float64(1.0)),
            "threads": wire.pack(np.int64(4)),  # reserved for the server
            "params.no_such_field": wire.pack(np.float64(1.0)),
        }

    @property
    def has_multiple_world_support(self):
        return True


class TestJoinLeaveWorld(_WithWorld, compliance.JoinLeaveWorld):
    @property
    def invalid_join_settings(self):
        return {"anything": wire.pack(np.int64(1))}


class TestReset(_WithWorld, compliance.Reset):
    def join_world(self):
        return self.connection.send(pb.JoinWorldRequest(world_name=self.world_name)).specs


class TestResetWorld(_WithWorld, compliance.ResetWorld):
    pass


class TestStep(_WithWorld, compliance.Step):
    def setUp(self):
        super().setUp()
        self._specs = self.connection.send(pb.JoinWorldRequest(world_name=self.world_name)).specs

    @property
    def specs(self):
        return self._specs

    @property
    def required_actions(self):
        return {wire.ACTION_UID: wire.pack(np.zeros((VEHICLES, 5), np.float32))}
