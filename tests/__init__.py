"""The tests of flapmav: one file per module, named after it (tests/cli/, tests/plots/,
tests/benchmark/ and tests/training/ mirror the package's and the repo's folders)."""
