"""A PPO run small enough for a test: 4 vehicles, 64 steps a rollout, a checkpoint every
256 steps; and a sweep file of such runs on the hover config."""

OVERRIDES = ["num_envs=4", "ppo.n_steps=64", "ppo.batch_size=128", "ppo.n_epochs=1", "checkpoint_every=256"]


def sweep_file(name: str, grid: str) -> str:
    """A sweep of one SB3 group of small hover runs, seed 0, over ``grid`` (TOML)."""
    overrides = ", ".join(f'"{o}"' for o in ["env.threads=1", *OVERRIDES])
    return f'trainer = "sb3"\nseeds = [0]\noverrides = [{overrides}]\n[[group]]\nname = "{name}"\nconfig = "hover.toml"\ngrid = {{ {grid} }}\n'
