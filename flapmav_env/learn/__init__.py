"""Learning: the training configs, the learners, training runs and time-to-MIM.

- :mod:`.config`: the training configs (``training/configs/*.toml``).
- :mod:`.learners`: the learners, one row each (SB3's PPO, SAC, TD3; SBX's; RLlib's PPO).
- :mod:`.train`: a training run with checkpoints, resume and evaluations (``flapmav train``).
- :mod:`.rllib`: the same for RLlib's PPO, which has an interface of its own.
- :mod:`.evaluation`: MIM's level and the evaluations during training (time-to-MIM).

This layer stands on :mod:`flapmav_env.envs` and :mod:`flapmav_env.study`; the commands
and the training benchmark stand on it.
"""
