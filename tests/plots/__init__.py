"""Tests of the pictures, flapmav_env.plots: each plot function writes a PNG."""
