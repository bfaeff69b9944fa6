"""Tests of the throughput benchmark, flapmav_env.benchmark."""
