"""RLlib's side of flapmav: a creator for ``ray.tune.register_env`` that builds the native
vector env inside each env runner, with seeds that never overlap across runners; the PPO
config from a training config; and the trained policy for the evaluation. Importing it
does not import Ray (the env runners import it; the functions that need Ray import it).

RLlib's new API stack (checked on 2.61) builds a runner's environments with
``gym.make_vec(name, num_envs=N, vectorization_mode=...)``. With
``config.env_runners(gym_env_vectorize_mode="vector_entry_point", num_envs_per_env_runner=N)``
it calls the registered creator with its ``EnvContext`` (the ``env_config`` dict, with the
runner's ``worker_index``) and ``num_envs = N``. So each runner steps its whole batch in
one Rust call, and the Rust object is built in the runner, never pickled::

    from ray.tune.registry import register_env
    from flapmav_env.envs.rllib import make_runner_env
    register_env("flapmav", make_runner_env)
    config.environment("flapmav", env_config={"task": "Hover", "w_energy": 2.0})

**Seeds.** RLlib resets runner w with ``seed + w``, and a vector env seeds sub-environment i
with ``seed + i`` (as ``SyncVectorEnv`` does), so runners 0 and 1 would share all streams
but one. :class:`RunnerVectorEnv` instead seeds sub-environment i of runner w from
``numpy.random.SeedSequence(seed, spawn_key=(w, i))``: a distinct 64-bit stream for every
(seed, runner, vehicle), the same on every machine (:func:`runner_seeds`).

**Training.** :func:`algorithm_config` turns a PPO config of ``training/configs/`` (the
file ``training/train_ppo.py`` reads for SB3) into RLlib's ``PPOConfig``, key by key
(:data:`SB3_TO_RLLIB`), with SB3's own defaults where the file is silent, so that both
trainers learn the same problem. :mod:`flapmav_env.learn.rllib` trains it (``flapmav train
--algo rllib-ppo``, ``training/train_rllib.py``).

**Evaluation.** :class:`RLlibPolicy` loads a checkpoint's module and observation filter
and acts deterministically, with SB3's ``predict`` signature, so that ``flapmav evaluate``
scores an RLlib policy as it scores an SB3 one.

Everything that needs Ray imports it inside the function (the ``scale`` extra).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import VectorWrapper
from gymnasium.wrappers.utils import RunningMeanStd

from .flapmav import ArrayVectorEnv, FlapMavVectorEnv
from .registry import REMOTE_ID, task_of, vector_creator

#: The name the creator is registered under (``config.environment(ENV_NAME, ...)``).
ENV_NAME = "flapmav"


def runner_seeds(seed: int, worker_index: int, num_envs: int) -> list[int]:
    """The seeds of the ``num_envs`` sub-environments of runner ``worker_index`` in a run
    seeded ``seed``: the first 64-bit word of ``SeedSequence(seed, spawn_key=(worker_index, i))``."""
    for name, value in (("seed", seed), ("worker_index", worker_index)):
        if not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} = {value!r} must be a whole number >= 0")
    if num_envs < 1:
        raise ValueError(f"num_envs = {num_envs} must be at least 1")
    return [
        int(np.random.SeedSequence(int(seed), spawn_key=(int(worker_index), i)).generate_state(1, np.uint64)[0])
        for i in range(num_envs)
    ]


def _runner_seed(
    seed: int | list[int | None] | None, worker_index: int, num_envs: int
) -> int | list[int | None] | None:
    # RLlib hands runner w the seed s + w; the stream key is (s + w, w, i), unique per vehicle.
    if isinstance(seed, (int, np.integer)):
        return list(runner_seeds(int(seed), worker_index, num_envs))
    return seed


class RunnerVectorEnv(FlapMavVectorEnv):
    """:class:`flapmav_env.envs.FlapMavVectorEnv` for one env runner: an int seed given to
    ``reset`` seeds the vehicles with :func:`runner_seeds` for this ``worker_index``."""

    def __init__(self, task: str, num_envs: int, *, worker_index: int = 0, **kwargs: Any):
        super().__init__(task, num_envs, **kwargs)
        self.worker_index = worker_index

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        return super().reset(seed=_runner_seed(seed, self.worker_index, self.num_envs), options=options)


def remote_runner_env(num_envs: int, *, worker_index: int = 0, **kwargs: Any) -> ArrayVectorEnv:
    """A :class:`flapmav_env.serving.remote.RemoteVectorEnv` for one env runner (``kwargs``:
    ``address``, ``task`` and the task's arguments), seeded as :class:`RunnerVectorEnv` is:
    a runner may fly its vehicles on a server (the ``server`` extra)."""
    RemoteVectorEnv: Any = vector_creator(REMOTE_ID)

    class RemoteRunnerVectorEnv(RemoteVectorEnv):
        def reset(
            self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
        ) -> tuple[np.ndarray, dict[str, Any]]:
            return super().reset(seed=_runner_seed(seed, worker_index, self.num_envs), options=options)

    return RemoteRunnerVectorEnv(num_envs=num_envs, **kwargs)


class ScaledReward(VectorWrapper):
    """SB3's ``VecNormalize(norm_reward=True)`` rule inside an env runner: each reward is
    divided by the running standard deviation of its vehicle's discounted return (reset
    when the episode ends) and clipped to ±``clip``. The raw reward stays in
    ``info["raw_reward"]``, and the step that ends an episode carries its whole raw return in
    ``info["episode_raw_return"]``, so that the logged returns are in the environment's units
    (:func:`log_raw_return`). Each runner keeps its own statistics; they scale the learning
    signal only, never what is evaluated."""

    def __init__(self, env: ArrayVectorEnv, gamma: float, clip: float = 10.0, epsilon: float = 1e-8):
        super().__init__(env)
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma = {gamma} must be in (0, 1]")
        if not clip > 0.0:
            raise ValueError(f"clip = {clip} must be > 0")
        self.gamma, self.clip, self.epsilon = gamma, clip, epsilon
        self.returns = np.zeros(env.num_envs)
        self.raw_returns = np.zeros(env.num_envs)
        self.resetting = np.zeros(env.num_envs, dtype=bool)
        self.return_rms = RunningMeanStd(shape=())

    def step(self, actions: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(actions)
        self.returns = self.returns * self.gamma + reward
        # Under NEXT_STEP autoreset the step after an episode's end is its reset (reward 0),
        # a step SB3's vector envs do not have: it does not enter the statistics.
        live = ~self.resetting
        if live.any():
            self.return_rms.update(self.returns[live])
        scaled = np.clip(reward / np.sqrt(self.return_rms.var + self.epsilon), -self.clip, self.clip)
        self.raw_returns += reward
        ended = terminated | truncated
        info = {
            **info,
            "raw_reward": np.asarray(reward, dtype=np.float64),
            "_raw_reward": np.ones(self.num_envs, dtype=bool),
            "episode_raw_return": np.where(ended, self.raw_returns, 0.0),
            "_episode_raw_return": ended.copy(),
        }
        self.resetting = ended
        self.returns[ended] = 0.0
        self.raw_returns[ended] = 0.0
        return obs, scaled.astype(reward.dtype), terminated, truncated, info


def make_runner_env(config: Mapping[str, Any]) -> ArrayVectorEnv | ScaledReward:
    """The creator to register with ``ray.tune.register_env``. ``config`` is RLlib's
    ``EnvContext``: the ``env_config`` (``task``, default "Hover", and any environment
    argument), with ``num_envs`` from RLlib; the runner's ``worker_index`` is read from it
    (an attribute of ``EnvContext``) or from the key of that name. A ``scale_reward`` entry
    (``{"gamma": ..., "clip": ...}``) wraps the env in :class:`ScaledReward`. With
    ``server = True`` the vehicles fly on a server (:func:`remote_runner_env`: ``address``,
    and ``task`` an environment's id)."""
    settings = dict(config)
    worker = getattr(config, "worker_index", settings.get("worker_index", 0))
    for key in ("worker_index", "num_workers", "remote", "vector_index"):  # EnvContext's own, if any
        settings.pop(key, None)
    num_envs = settings.pop("num_envs", 1)
    scale = settings.pop("scale_reward", None)
    env: ArrayVectorEnv
    if settings.pop("server", False):
        env = remote_runner_env(num_envs, worker_index=worker, **settings)
    else:
        env = RunnerVectorEnv(settings.pop("task", "Hover"), num_envs, worker_index=worker, **settings)
    return ScaledReward(env, **scale) if scale else env


def log_raw_return(*, episode: Any, metrics_logger: Any = None, **_: Any) -> None:
    """RLlib's ``on_episode_end`` callback: logs the episode's return in the environment's
    units as ``episode_return_raw``, when the rewards were scaled (:class:`ScaledReward`).
    It is read from the last step's info, since RLlib hands the callback only the episode's
    last chunk (the steps since the last sample), not the whole episode."""
    infos = episode.get_infos()
    last = infos[-1] if len(infos) else {}
    if "episode_raw_return" in last and metrics_logger is not None:
        metrics_logger.log_value("episode_return_raw", float(last["episode_raw_return"]), reduce="mean", window=100)


#: RLlib's PPO settings for the keys of a config's ``[ppo]`` section (SB3's names).
#: ``policy_kwargs`` (``net_arch``, ``log_std_init``) become the model config.
SB3_TO_RLLIB: dict[str, str] = {
    "learning_rate": "lr",
    "batch_size": "minibatch_size",
    "n_epochs": "num_epochs",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
}
_PPO_KEYS = {*SB3_TO_RLLIB, "n_steps", "policy_kwargs"}


def sb3_ppo_defaults() -> dict[str, Any]:
    """SB3's PPO defaults for the keys RLlib is given (read from SB3 itself)."""
    from stable_baselines3 import PPO

    return {k: p.default for k, p in inspect.signature(PPO.__init__).parameters.items() if k in _PPO_KEYS}


def sb3_normalize_defaults() -> dict[str, Any]:
    """SB3's ``VecNormalize`` defaults (its own discount for the return statistics, not PPO's)."""
    from stable_baselines3.common.vec_env import VecNormalize

    return {
        k: p.default
        for k, p in inspect.signature(VecNormalize.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


def algorithm_config(cfg: Mapping[str, Any], seed: int, num_env_runners: int = 0) -> Any:
    """RLlib's ``PPOConfig`` for a PPO config (:func:`flapmav_env.learn.config.train_config`).

    - The ``num_envs`` vehicles are split evenly over the env runners (the local one when
      ``num_env_runners`` is 0); one iteration collects ``n_steps`` steps of each, as an SB3
      rollout does.
    - The MLPs are SB3's: ``net_arch`` hidden layers, tanh, separate policy and value nets,
      a state-independent log-std started at ``log_std_init`` (:func:`init_log_std`).
    - ``[normalize]``: observations through RLlib's ``MeanStdFilter`` (``clip_obs``),
      rewards through :class:`ScaledReward` (SB3's rule), and no KL penalty or value
      clipping (SB3 has neither).
    - What stays RLlib's own: advantages are standardised over the whole batch (SB3: per
      minibatch), and the episodes are cut into RLlib's fragments.
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    unknown = sorted(set(cfg["ppo"]) - _PPO_KEYS)
    if unknown:
        raise ValueError(f"[ppo] {', '.join(unknown)}: not mapped to RLlib (known: {', '.join(sorted(_PPO_KEYS))})")
    if num_env_runners < 0:
        raise ValueError(f"num_env_runners = {num_env_runners} must be >= 0")
    runners = max(1, num_env_runners)
    if cfg["num_envs"] % runners:
        raise ValueError(f"num_envs = {cfg['num_envs']} must be a multiple of num_env_runners = {num_env_runners}")
    ppo = {**sb3_ppo_defaults(), **cfg["ppo"]}
    ppo.pop("policy_kwargs", None)
    policy = _policy(cfg)
    norm = {**sb3_normalize_defaults(), **cfg["normalize"]}
    if cfg["env_id"] == REMOTE_ID:  # on a server: address, task (an id) and its arguments
        env_config: dict[str, Any] = {"server": True, **cfg["env"]}
    else:
        env_config = {"task": task_of(cfg["env_id"]), **cfg["env"]}
    if norm["norm_reward"]:
        env_config["scale_reward"] = {"gamma": norm["gamma"], "clip": norm["clip_reward"], "epsilon": norm["epsilon"]}
    clip_obs = norm["clip_obs"]
    connector = (
        (lambda env=None, spaces=None, device=None: MeanStdFilter(clip_by_value=clip_obs)) if norm["norm_obs"] else None
    )
    register_env(ENV_NAME, make_runner_env)
    n_steps = ppo.pop("n_steps")
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config)
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=cfg["num_envs"] // runners,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=n_steps,
            env_to_module_connector=connector,
        )
        .training(
            train_batch_size_per_learner=n_steps * cfg["num_envs"],
            use_kl_loss=False,
            vf_clip_param=float("inf"),
            grad_clip_by="global_norm",
            **{SB3_TO_RLLIB[k]: v for k, v in ppo.items()},
        )
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=list(policy["net_arch"]),
                fcnet_activation="tanh",
                vf_share_layers=False,
                free_log_std=True,
            )
        )
        .callbacks(on_episode_end=log_raw_return)
        .debugging(seed=seed)
    )


def _policy(cfg: Mapping[str, Any]) -> dict[str, Any]:
    # SB3's MlpPolicy for PPO: two hidden layers of 64 and log_std_init 0 unless told.
    return {"net_arch": [64, 64], "log_std_init": 0.0, **(cfg["ppo"].get("policy_kwargs") or {})}


def build_algorithm(cfg: Mapping[str, Any], seed: int, num_env_runners: int = 0) -> Any:
    """The PPO ``Algorithm`` of :func:`algorithm_config`, its log-std started at the
    config's ``log_std_init`` (:func:`init_log_std`). Ray must be initialised."""
    algo = algorithm_config(cfg, seed, num_env_runners).build_algo()
    init_log_std(algo, _policy(cfg)["log_std_init"])
    return algo


def init_log_std(algo: Any, value: float) -> None:
    """Starts the policy's log-std at ``value`` (SB3's ``log_std_init``; RLlib starts it at
    0), in the learner and in every env runner."""
    import torch

    def fill(learner: Any) -> None:
        with torch.no_grad():
            learner.module["default_policy"].pi.log_std.fill_(value)

    algo.learner_group.foreach_learner(fill)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True)


def node_ids(algo: Any) -> list[str]:
    """The Ray node of each env runner (the local one first)."""
    import ray

    return list(algo.env_runner_group.foreach_env_runner(lambda _: ray.get_runtime_context().get_node_id()))


class RLlibPolicy:
    """A policy saved by :mod:`flapmav_env.learn.rllib` (an RLlib checkpoint folder), acting
    deterministically (the mean of its Gaussian) on raw observations, with SB3's
    ``predict`` signature: the observation filter's frozen statistics, the module, then
    RLlib's own mapping of the module's [-1, 1] output onto the action bounds."""

    def __init__(self, checkpoint: Path):
        import torch
        from ray.rllib.connectors.env_to_module import MeanStdFilter
        from ray.rllib.core.rl_module.rl_module import RLModule
        from ray.rllib.utils.filter import RunningStat

        torch.set_num_threads(1)  # the same arithmetic on every machine and run
        checkpoint = Path(checkpoint).resolve()  # Ray reads paths as URIs: a relative one has no scheme
        self.module = RLModule.from_checkpoint(
            checkpoint / "learner_group" / "learner" / "rl_module" / "default_policy"
        )
        self.filter: dict[str, Any] | None = None
        path = checkpoint / "env_runner" / "env_to_module_connector" / "MeanStdFilter"
        if path.exists():
            connector = MeanStdFilter()
            connector.input_observation_space = self.module.observation_space  # the filter's shape
            connector.restore_from_path(path)
            states: dict[Any, Any] = connector.get_state()
            state = states[None]  # a single agent's filter is keyed None
            stats = RunningStat.from_state(state["running_stats"][0])
            self.filter = {"mean": stats.mean, "std": stats.std, "clip": state["clip_by_value"]}

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """The observations as the module saw them in training (RLlib's ``MeanStdFilter``)."""
        from ray.rllib.utils.numpy import SMALL_NUMBER

        if self.filter is None:
            return obs
        x = (obs - self.filter["mean"]) / (self.filter["std"] + SMALL_NUMBER)
        return (
            np.clip(x, -self.filter["clip"], self.filter["clip"]).astype(obs.dtype)
            if self.filter["clip"]
            else x.astype(obs.dtype)
        )

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        import torch
        from ray.rllib.utils.spaces.space_utils import unsquash_action

        obs = np.asarray(observation, dtype=np.float32)
        batch = obs[None] if obs.ndim == 1 else obs
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.from_numpy(self.normalize(batch))})
            dist = self.module.get_inference_action_dist_cls().from_logits(out["action_dist_inputs"])
            raw = np.asarray((dist.to_deterministic() if deterministic else dist).sample())
        space = self.module.action_space
        assert space is not None, "a module restored from a checkpoint knows its action space"
        actions = np.stack([unsquash_action(a, space) for a in raw]).astype(np.float32)
        return (actions[0] if obs.ndim == 1 else actions), None
