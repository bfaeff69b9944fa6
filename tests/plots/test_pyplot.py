"""flapmav_env.plots (its __init__): pyplot() is matplotlib on the Agg backend."""

from flapmav_env.plots import pyplot


def test_pyplot_draws_to_files_only():
    plt = pyplot()
    assert plt.get_backend().lower() == "agg"
