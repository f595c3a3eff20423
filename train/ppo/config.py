"""Training settings: one PPO configuration for all three systems.

The paper kept its library's defaults (OpenAI Baselines PPO2) to show that the
action space, not tuning, makes the difference; so do we. Where rsl_rl and
Baselines name the same knob, the value is Baselines' ``ppo2.learn`` default:

| field | value | source |
| --- | --- | --- |
| rollout batch | 2048 env steps per update | ppo2 nsteps = 2048 (one env in the paper) = num_envs x steps_per_env here |
| epochs | 4 | ppo2 noptepochs |
| mini-batches | 4 | ppo2 nminibatches |
| clip | 0.2 | ppo2 cliprange |
| gamma, lambda | 0.99, 0.95 | ppo2 |
| learning rate | 3e-4, fixed | ppo2 lr (its MuJoCo defaults anneal it linearly: ``schedule="linear"``, which skatesim adds to rsl_rl's fixed and adaptive) |
| value loss coef | 0.5 | ppo2 vf_coef |
| max grad norm | 0.5 | ppo2 max_grad_norm |
| entropy coef | 0.01 | rsl_rl's default (ppo2's is 0; a small bonus keeps the discrete policy exploring) |
| networks | 2 x 64, tanh, actor and critic | the paper (Baselines' default MLP) |
| observation normalisation | on | Baselines' VecNormalize, used for MuJoCo tasks |
"""
from __future__ import annotations

import types
import typing
from dataclasses import asdict, dataclass, field

from skatesim.envs.config import RENAMED as ENV_RENAMED
from skatesim.envs.config import SECTIONS as ENV_SECTIONS
from skatesim.envs.config import EnvConfig

DISTRIBUTION = "skatesim.train.ppo.distribution:TernaryCategorical"
SCHEDULES = ("fixed", "adaptive", "linear")


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters and network shape, as given to rsl_rl."""
    steps_per_update: int = 2048
    num_learning_epochs: int = 4
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    learning_rate: float = 3e-4
    schedule: str = "fixed"  # "fixed", "adaptive" (rsl_rl's KL-driven) or "linear" (Baselines' anneal to 0)
    value_loss_coef: float = 0.5
    max_grad_norm: float = 0.5
    entropy_coef: float = 0.01
    hidden_dims: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    obs_normalization: bool = True

    def __post_init__(self):
        if self.steps_per_update < 1 or self.num_learning_epochs < 1 or self.num_mini_batches < 1:
            raise ValueError("PPOConfig: steps_per_update, num_learning_epochs, num_mini_batches must be >= 1")
        if not (0 < self.gamma <= 1 and 0 <= self.lam <= 1):
            raise ValueError(f"PPOConfig: gamma {self.gamma} and lam {self.lam} must lie in (0, 1]")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"PPOConfig: schedule '{self.schedule}' is not one of {', '.join(SCHEDULES)}")
        if not self.learning_rate > 0:
            raise ValueError(f"PPOConfig: learning_rate = {self.learning_rate} must be > 0")
        dims = self.hidden_dims
        if (not isinstance(dims, (list, tuple)) or not dims
                or any(isinstance(d, bool) or not isinstance(d, int) or d < 1 for d in dims)):
            raise ValueError(f"PPOConfig: hidden_dims = {list(dims) if isinstance(dims, (list, tuple)) else dims!r} "
                             "must be a non-empty list of layer widths, each an integer >= 1 (e.g. [64, 64])")

    def learning_rate_at(self, iteration: int, iterations: int) -> float | None:
        """The linear schedule's rate for 0-based ``iteration`` of ``iterations``: Baselines'
        ``lr * (1 - iteration / iterations)``, so the last update still moves; None for the
        schedules rsl_rl runs itself."""
        if self.schedule != "linear":
            return None
        return self.learning_rate * (1.0 - min(iteration, iterations - 1) / iterations)


@dataclass(frozen=True)
class TrainConfig:
    """A training run: env and PPO configs, length, checkpointing, seed and warm start."""
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    total_steps: int = 100_000  # env steps
    save_interval: int = 10  # iterations between checkpoints
    seed: int = 0
    init_from: str | None = None  # checkpoint whose networks start this run (transfer)
    # the final policy is the mean of the weights saved from this fraction of the run on
    # (train/ppo/averaging.py); None: the last checkpoint's
    average_from: float | None = None
    # threads torch runs the policy and the PPO update on; None: torch's default, one per core.
    # The networks' matrices are too small to split well, and a second thread on a core that
    # something else is using (the simulator's threads, another run) cuts training to between
    # a half and a quarter of its rate: benchmarks/bench_threads.py. The weights do not depend on it.
    torch_threads: int | None = 1

    def __post_init__(self):
        if self.torch_threads is not None and (isinstance(self.torch_threads, bool)
                                               or not isinstance(self.torch_threads, int) or self.torch_threads < 1):
            raise ValueError(f"TrainConfig: torch_threads = {self.torch_threads!r} must be an integer >= 1, "
                             "or None (torch's default, one per core)")
        if self.total_steps < 1:
            raise ValueError(f"TrainConfig: total_steps = {self.total_steps} must be >= 1")
        if self.save_interval < 1:
            raise ValueError(f"TrainConfig: save_interval = {self.save_interval} must be >= 1")
        if self.ppo.num_mini_batches > self.steps_per_iteration:
            # rsl_rl would split the batch into empty mini-batches and crawl through them
            raise ValueError(f"TrainConfig: ppo.num_mini_batches = {self.ppo.num_mini_batches} is more than the "
                             f"{self.steps_per_iteration} env steps of one iteration (env.num_envs "
                             f"{self.env.num_envs} x {self.steps_per_env} steps); choose at most "
                             f"{self.steps_per_iteration}")
        if self.average_from is not None and not 0.0 <= self.average_from < 1.0:
            raise ValueError(f"TrainConfig: average_from = {self.average_from} must lie in [0, 1) "
                             "(the fraction of the run after which saved weights are averaged), or be None")

    @property
    def steps_per_env(self) -> int:
        """Control steps each environment takes per PPO update."""
        return max(1, round(self.ppo.steps_per_update / self.env.num_envs))

    @property
    def steps_per_iteration(self) -> int:
        """Env steps per PPO update, over all environments."""
        return self.steps_per_env * self.env.num_envs

    @property
    def iterations(self) -> int:
        """PPO updates needed to reach ``total_steps``."""
        return max(1, -(-self.total_steps // self.steps_per_iteration))

    def rsl_rl_dict(self) -> dict:
        """The train_cfg dict rsl-rl-lib 5.5.1's OnPolicyRunner expects."""
        p = self.ppo
        model = {"class_name": "MLPModel", "hidden_dims": list(p.hidden_dims), "activation": p.activation,
                 "obs_normalization": p.obs_normalization}
        return {
            "num_steps_per_env": self.steps_per_env,
            "save_interval": self.save_interval,
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "check_for_nan": True,
            "algorithm": {
                "class_name": "PPO", "num_learning_epochs": p.num_learning_epochs,
                "num_mini_batches": p.num_mini_batches, "clip_param": p.clip_param, "gamma": p.gamma,
                "lam": p.lam, "learning_rate": p.learning_rate,
                # rsl_rl knows fixed and adaptive; the runner sets the linear schedule's rate per update
                "schedule": "fixed" if p.schedule == "linear" else p.schedule,
                "value_loss_coef": p.value_loss_coef, "max_grad_norm": p.max_grad_norm,
                "entropy_coef": p.entropy_coef,
            },
            "actor": {**model, "distribution_cfg": {"class_name": DISTRIBUTION}},
            "critic": dict(model),
        }

    def to_dict(self) -> dict:
        """The config as a plain (JSON-ready) dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        """Rebuild a config from :meth:`to_dict`'s output (lists back to tuples)."""
        ppo = dict(d["ppo"])
        ppo["hidden_dims"] = tuple(ppo["hidden_dims"])
        rest = {k: v for k, v in d.items() if k not in ("env", "ppo")}
        return cls(env=EnvConfig.from_dict(d["env"]), ppo=PPOConfig(**ppo), **rest)


def _optional(kind) -> tuple[object, bool]:
    """``T | None`` as (T, True); any other type as (it, False)."""
    args = typing.get_args(kind)
    if typing.get_origin(kind) in (typing.Union, types.UnionType) and type(None) in args:
        rest = tuple(a for a in args if a is not type(None))
        return (rest[0] if len(rest) == 1 else typing.Union[rest]), True
    return kind, False


def _coerce(owner: str, name: str, kind, text: str):
    """``text`` (YAML scalar or list) as a value of the field's declared type ``kind`` (a type,
    as ``typing.get_type_hints`` resolves the dataclass's annotation)."""
    import yaml

    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        value = text
    kind, optional = _optional(kind)
    if value is None and optional:
        return None
    base = typing.get_origin(kind) or kind
    if base is tuple:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{owner}.{name} must be a list such as [0.5, 1.0], got {text!r}")
        item = float if float in typing.get_args(kind) else int
        try:
            return tuple(item(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"{owner}.{name} must be a list of {item.__name__}s, got {text!r}") from None
    if base is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{owner}.{name} must be true or false, got {text!r}")
        return value
    if base is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{owner}.{name} must be an integer, got {text!r}")
        return value
    if base is float:
        if isinstance(value, str):  # YAML 1.1 reads 3e-4 (no dot) as text
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{owner}.{name} must be a number, got {text!r}")
        return float(value)
    return text  # str and Literal-name fields take the text as written (the dataclass checks the name)


def apply_overrides(cfg: TrainConfig, assignments) -> TrainConfig:
    """``cfg`` with ``section.field=value`` assignments applied (sections ``env``, ``env.warp``,
    ``ppo``; top-level fields without one), each value parsed as the field's type
    and validated by the dataclasses; errors name the assignment and the field."""
    from dataclasses import fields, replace

    changes: dict[str, dict] = {"": {}, "env": {}, "ppo": {}}
    for item in assignments:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {item!r}: expected section.field=value, e.g. ppo.learning_rate=3e-4")
        key = key.strip()
        if key.startswith("env.") and key[4:] in ENV_RENAMED:  # a key that moved, as older scripts write it
            key = "env." + ENV_RENAMED[key[4:]]
        section, _, name = key.rpartition(".")
        head, _, sub = section.partition(".")  # env.warp.njmax: field njmax of the env's section warp
        if section not in changes and not (head == "env" and sub in ENV_SECTIONS):
            raise ValueError(f"--set {item!r}: unknown section '{section}' (env, "
                             f"{''.join(f'env.{k}, ' for k in ENV_SECTIONS)}ppo, or none for "
                             f"{', '.join(f.name for f in fields(TrainConfig) if f.name not in ('env', 'ppo'))})")
        owner = ENV_SECTIONS[sub] if sub else {"": TrainConfig, "env": EnvConfig, "ppo": PPOConfig}[section]
        hints = typing.get_type_hints(owner)  # the annotations are strings (postponed evaluation)
        declared = {f.name: hints[f.name] for f in fields(owner) if f.name not in ("env", "ppo") or section}
        if name not in declared:
            raise ValueError(f"--set {item!r}: {owner.__name__} has no field '{name}' "
                             f"(fields: {', '.join(declared)})")
        try:
            changes[head][f"{sub}.{name}" if sub else name] = _coerce(section or "train", name, declared[name], text)
        except ValueError as e:
            raise ValueError(f"--set {item!r}: {e}") from None
    try:
        env = cfg.env.replace(**changes["env"])
        ppo = replace(cfg.ppo, **changes["ppo"])
        return replace(cfg, env=env, ppo=ppo, **changes[""])
    except (TypeError, ValueError) as e:
        raise ValueError(f"--set: {e}") from None
