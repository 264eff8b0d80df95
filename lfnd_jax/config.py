"""Structured configuration: the dataclasses Hydra composes, presets, resolution and validation.

The same `TrainConfig` drives the CLI (`python -m lfnd_jax.train`) and `make_train_fn`:
`compose_config([...overrides])` builds it from `lfnd_jax/conf/` exactly as the CLI does.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional

from omegaconf import DictConfig, OmegaConf

CONF_DIR = Path(__file__).parent / "conf"

ENV_NAMES = ("halfcheetah", "hopper", "humanoid", "humanoidstandup", "inverted_pendulum", "walker2d")  # the paper's
TEST_ENV_NAMES = ("cartpole",)  # pure-JAX CPU smoke/test envs (lfnd_jax/cartpole.py), not the paper's
BRAX_BACKENDS = ("mjx", "generalized", "positional", "spring")  # the paper's envs run on these
JAX_BACKEND = "jax"  # the test envs' only backend: they are plain JAX functions
BACKENDS = BRAX_BACKENDS + (JAX_BACKEND,)
ALGO_NAMES = ("ppo", "trpo")
METHOD_NAMES = ("rl", "lfnd", "lfnd_now", "il", "lba", "pofd")
DEMO_METHODS = ("lfnd", "lfnd_now", "il", "lba", "pofd")  # methods that need demonstrations
JOINT_METHODS = ("lfnd", "lfnd_now")  # methods whose policy loss is Eq. 1's l_d + lam * l_e
WEIGHTINGS = ("one_zero", "linear", "log", "uniform")
POLICY_SCALES = ("learned", "state")  # networks.policy_mlp
# The `method.*` keys each method reads (its conf/method/*.yaml lists them). Any other key must
# keep its default, so that a setting the run would ignore is an error rather than a no-op.
METHOD_KEYS = {
    "rl": (),
    "lfnd": ("weighting", "delta", "unit_mean_weights", "lam", "bootstrap_truncated", "normalize_with_demos", "demo_batch_size", "demo_fits_scale"),
    "lfnd_now": ("lam", "bootstrap_truncated", "normalize_with_demos", "demo_batch_size", "demo_fits_scale"),
    "il": ("demo_batch_size", "demo_fits_scale"),
    "lba": ("pretrain_steps", "demo_batch_size", "freeze_statistics", "demo_fits_scale"),
    "pofd": ("pofd_lambda", "d_steps", "d_learning_rate", "d_hidden_sizes"),
}
SIZE_NAMES = ("auto", "tiny", "cpu", "gpu")


class ConfigError(ValueError):
    """A user-facing configuration problem; the CLI prints its message without a traceback."""


def first_line(err: BaseException) -> str:
    """The first line of an exception's message (its type's name if it has none), for quoting a
    library's error inside a one-line `ConfigError`."""
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


@dataclass
class EnvConfig:
    """The environment and its per-env PPO hyperparameters (`conf/env/*.yaml`)."""

    name: str = "walker2d"
    backend: str = "mjx"
    episode_length: int = 1000
    action_repeat: int = 1
    num_timesteps: float = 5e7  # full-scale (GPU) budget; `size` presets override it
    reward_scaling: float = 1.0
    discounting: float = 0.97
    learning_rate: float = 3e-4
    entropy_cost: float = 1e-3
    unroll_length: int = 20
    num_updates_per_batch: int = 8  # SGD epochs over each batch


@dataclass
class AlgoConfig:
    """The base RL algorithm (`conf/algo/*.yaml`): PPO's fields, then TRPO's."""

    name: str = "ppo"
    clip_eps: float = 0.2  # the paper's PPO epsilon (Eq. 4)
    gae_lambda: float = 0.95
    value_cost: float = 0.5
    normalize_advantage: bool = True
    max_grad_norm: Optional[float] = None
    max_kl: float = 0.01  # the paper's TRPO beta (Eq. 3): trust-region radius in mean KL
    cg_iters: int = 10
    cg_damping: float = 0.1
    max_backtracks: int = 10
    backtrack_coef: float = 0.5
    kl_on_demos: bool = True  # TRPO's trust region also covers the demo states (lfnd, lfnd_now)
    value_learning_rate: float = 1e-3  # TRPO's critic Adam (PPO uses env.learning_rate)
    value_epochs: int = 10  # TRPO's critic epochs of size.num_minibatches (PPO: env.num_updates_per_batch)
    policy_scale: str = "learned"  # the policy Gaussian's scale: "learned" (one vector for all states, OpenAI baselines') | "state" (a network output, brax's)


@dataclass
class MethodConfig:
    """How demonstrations enter training (`conf/method/*.yaml`)."""

    name: str = "rl"
    weighting: str = "linear"  # one_zero | linear | log | uniform (Eqs. 5-7)
    delta: float = 10.0  # the linear form's delta (Eq. 6)
    unit_mean_weights: bool = False  # lfnd: train on w / mean(w) over the set, Eqs. 5-7's ranking at LfND-noW's scale (beyond the paper)
    lam: float = 1.0  # the trade-off lambda of Eq. 1: loss = l_d + lam * l_e
    bootstrap_truncated: bool = False  # lfnd, lfnd_now: Q of a demo cut by the time limit goes on with the critic's V (beyond the paper)
    normalize_with_demos: bool = False  # lfnd, lfnd_now: observation statistics start from the demo states, as IL's and LbA's do (beyond the paper)
    demo_batch_size: int = 1024  # demo instances per minibatch step (lfnd, lfnd_now; il and lba's BC)
    demo_fits_scale: bool = True  # lfnd, lfnd_now, il, lba: the demo NLL trains the policy's scale too (the paper's Eq. 2); false: its mean only
    pretrain_steps: int = 10000  # lba: Adam steps of behaviour cloning before RL
    freeze_statistics: bool = True  # lba: the observation statistics stay the demo states' that pre-training saw (false: they run on over the rollouts)
    pofd_lambda: float = 0.1  # pofd: lambda_1 of r' = r - lambda_1 log D(s, a)
    d_steps: int = 5  # pofd: discriminator Adam steps per iteration (minibatches of the rollout)
    d_learning_rate: float = 3e-4  # pofd: the discriminator's Adam step size
    d_hidden_sizes: List[int] = field(default_factory=lambda: [100, 100])  # pofd: discriminator MLP


@dataclass
class SizeConfig:
    """Scale preset (`conf/size/*.yaml`). `auto` leaves every field None and takes `cpu` or `gpu`."""

    name: str = "auto"
    num_envs: Optional[int] = None
    batch_size: Optional[int] = None  # sequences of `unroll_length` per minibatch (brax's meaning)
    num_minibatches: Optional[int] = None
    num_evals: Optional[int] = None
    num_eval_envs: Optional[int] = None
    num_timesteps: Optional[float] = None  # None: the env's budget
    episode_length: Optional[int] = None  # None: the env's
    unroll_length: Optional[int] = None  # None: the env's
    policy_hidden_sizes: Optional[List[int]] = None
    value_hidden_sizes: Optional[List[int]] = None


@dataclass
class TrainConfig:
    """Everything one training run needs (`conf/config.yaml`)."""

    env: EnvConfig = field(default_factory=EnvConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    method: MethodConfig = field(default_factory=MethodConfig)
    size: SizeConfig = field(default_factory=SizeConfig)
    seed: int = 0
    num_timesteps: Optional[float] = None  # overrides the size preset and the env
    demos: Optional[str] = None  # a shipped set's name or a .npz path; None: the env's shipped set
    run_dir: Optional[str] = None  # None: Hydra's run directory (CLI) / no files (library)
    checkpoint_every: int = 1  # save the whole train state every N evaluation chunks; 0: never
    keep_checkpoints: int = 2  # how many of the latest checkpoints to keep
    num_devices: Optional[int] = None  # local devices to shard the envs over; None: all that divide num_envs
    distributed: bool = False  # one process per host: jax.distributed.initialize() first (parallel.initialize_distributed)


@dataclass(frozen=True)
class Schedule:
    """Derived sizes of one run, fixed at trace time."""

    num_envs: int
    batch_size: int
    num_minibatches: int
    unroll_length: int
    num_unrolls: int  # sequential unrolls per iteration
    env_steps_per_iter: int
    iters_per_eval: int
    num_evals: int
    num_iterations: int
    episode_length: int
    num_eval_envs: int
    policy_hidden_sizes: tuple
    value_hidden_sizes: tuple


def register_configs() -> None:
    """Register the schemas with Hydra's ConfigStore (idempotent)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="config_schema", node=TrainConfig)


def compose_config(overrides: Optional[list] = None) -> DictConfig:
    """Compose `conf/config.yaml` with CLI-style overrides, exactly as `python -m lfnd_jax.train`."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides or []))


def to_train_config(cfg: Any) -> TrainConfig:
    """Accept a `TrainConfig`, a Hydra `DictConfig` or a plain dict; return a `TrainConfig`."""
    if isinstance(cfg, TrainConfig):
        return cfg
    if isinstance(cfg, dict):
        cfg = OmegaConf.create(cfg)
    schema = OmegaConf.structured(TrainConfig)
    keep = {k: cfg[k] for k in cfg if k != "hydra"}
    return OmegaConf.to_object(OmegaConf.merge(schema, keep))


def resolve_size(cfg: TrainConfig, backend: Optional[str] = None) -> tuple[TrainConfig, str]:
    """Replace `size=auto` by the `cpu` or `gpu` preset for the device found.

    Fields set explicitly (non-None) on an `auto` size win over the preset. Returns the new
    config and a sentence saying what was chosen.
    """
    if cfg.size.name != "auto":
        return cfg, f"size={cfg.size.name}"
    if backend is None:
        import jax

        backend = jax.default_backend()
    chosen = "cpu" if backend == "cpu" else "gpu"
    preset = OmegaConf.to_object(
        OmegaConf.merge(OmegaConf.structured(SizeConfig), OmegaConf.load(CONF_DIR / "size" / f"{chosen}.yaml"))
    )
    merged = {
        f.name: getattr(cfg.size, f.name) if getattr(cfg.size, f.name) is not None else getattr(preset, f.name)
        for f in dataclasses.fields(SizeConfig)
    }
    merged["name"] = chosen
    why = "no accelerator found" if chosen == "cpu" else f"{backend} device found"
    return dataclasses.replace(cfg, size=SizeConfig(**merged)), f"size=auto -> {chosen} ({why})"


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _one_of(value: str, valid: tuple, option: str) -> None:
    _require(value in valid, f"unknown {option} '{value}'; valid: {', '.join(valid)}")


def default_backend(name: str) -> str:
    """The backend an env runs on when none is given: MJX, or `jax` for the test envs."""
    return JAX_BACKEND if name in TEST_ENV_NAMES else "mjx"


def check_env(name: str, backend: str, backend_option: str = "env.backend") -> None:
    """An env name and a backend it runs on: the paper's envs take a brax backend, the test envs
    (`cartpole`) only `jax`; otherwise a `ConfigError` naming `backend_option`."""
    _one_of(name, tuple(sorted(ENV_NAMES + TEST_ENV_NAMES)), "env")
    _one_of(backend, BACKENDS, backend_option)
    if name in TEST_ENV_NAMES:
        _require(backend == JAX_BACKEND, f"{backend_option} '{backend}' is a brax backend; env '{name}' is pure JAX: use {backend_option}={JAX_BACKEND}")
    else:
        _require(backend in BRAX_BACKENDS, f"{backend_option} '{backend}' is only for {', '.join(TEST_ENV_NAMES)}; env '{name}' runs on {', '.join(BRAX_BACKENDS)}")


@functools.lru_cache(maxsize=None)
def method_defaults(name: str) -> MethodConfig:
    """The `MethodConfig` that `method=NAME` composes to: the schema's defaults under
    `conf/method/NAME.yaml`."""
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(MethodConfig), OmegaConf.load(CONF_DIR / "method" / f"{name}.yaml")))


def check_method_keys(m: MethodConfig) -> None:
    """A `ConfigError` for a `method.*` key set away from its default on a method that does not
    read it (`METHOD_KEYS`), or for `method.delta` set with a weighting other than `linear`."""
    takes = METHOD_KEYS[m.name]
    schema, composed = MethodConfig(), method_defaults(m.name)
    for f in dataclasses.fields(MethodConfig):
        value = getattr(m, f.name)
        if f.name == "name" or f.name in takes or value in (getattr(schema, f.name), getattr(composed, f.name)):
            continue
        readers = [name for name in METHOD_NAMES if f.name in METHOD_KEYS[name]]
        reads = ", ".join(f"method.{key}" for key in takes) or "no method.* keys"
        raise ConfigError(f"method.{f.name} does not apply to method={m.name}, which reads {reads}; method.{f.name} is for method={'/'.join(readers)}")
    _require(
        "delta" not in takes or m.weighting == "linear" or m.delta == schema.delta,
        f"method.delta is the linear weighting's (Eq. 6) and method.weighting is '{m.weighting}': drop method.delta or set method.weighting=linear",
    )


def validate(cfg: TrainConfig) -> None:
    """Check names and numbers before anything compiles; raise `ConfigError` naming the option."""
    check_env(cfg.env.name, cfg.env.backend)
    _one_of(cfg.algo.name, ALGO_NAMES, "algo")
    _one_of(cfg.method.name, METHOD_NAMES, "method")
    _one_of(cfg.method.weighting, WEIGHTINGS, "method.weighting")
    _one_of(cfg.algo.policy_scale, POLICY_SCALES, "algo.policy_scale")
    _one_of(cfg.size.name, SIZE_NAMES, "size")
    check_method_keys(cfg.method)
    m, e, a = cfg.method, cfg.env, cfg.algo
    _require(m.delta > 0, f"method.delta must be > 0, got {m.delta}")
    _require(m.lam >= 0, f"method.lam must be >= 0, got {m.lam}")
    _require(m.demo_batch_size > 0, f"method.demo_batch_size must be > 0, got {m.demo_batch_size}")
    _require(m.pretrain_steps >= 0, f"method.pretrain_steps must be >= 0, got {m.pretrain_steps}")
    _require(m.pofd_lambda >= 0, f"method.pofd_lambda must be >= 0, got {m.pofd_lambda}")
    _require(m.d_steps >= 1, f"method.d_steps must be >= 1, got {m.d_steps}")
    _require(m.d_learning_rate > 0, f"method.d_learning_rate must be > 0, got {m.d_learning_rate}")
    _require(
        len(m.d_hidden_sizes) >= 1 and all(h >= 1 for h in m.d_hidden_sizes),
        f"method.d_hidden_sizes must be a non-empty list of sizes >= 1, got {list(m.d_hidden_sizes)}",
    )
    _require(0 < e.discounting <= 1, f"env.discounting must be in (0, 1], got {e.discounting}")
    _require(e.reward_scaling > 0, f"env.reward_scaling must be > 0, got {e.reward_scaling}")
    _require(e.learning_rate > 0, f"env.learning_rate must be > 0, got {e.learning_rate}")
    _require(e.action_repeat >= 1, f"env.action_repeat must be >= 1, got {e.action_repeat}")
    _require(e.num_updates_per_batch >= 1, f"env.num_updates_per_batch must be >= 1, got {e.num_updates_per_batch}")
    _require(a.clip_eps > 0, f"algo.clip_eps must be > 0, got {a.clip_eps}")
    _require(0 <= a.gae_lambda <= 1, f"algo.gae_lambda must be in [0, 1], got {a.gae_lambda}")
    _require(a.max_kl > 0, f"algo.max_kl must be > 0, got {a.max_kl}")
    _require(a.cg_iters >= 1, f"algo.cg_iters must be >= 1, got {a.cg_iters}")
    _require(a.cg_damping > 0, f"algo.cg_damping must be > 0 (F is singular without it), got {a.cg_damping}")
    _require(a.max_backtracks >= 1, f"algo.max_backtracks must be >= 1, got {a.max_backtracks}")
    _require(0 < a.backtrack_coef < 1, f"algo.backtrack_coef must be in (0, 1), got {a.backtrack_coef}")
    _require(a.value_learning_rate > 0, f"algo.value_learning_rate must be > 0, got {a.value_learning_rate}")
    _require(a.value_epochs >= 1, f"algo.value_epochs must be >= 1, got {a.value_epochs}")
    for name, value in (("num_timesteps", cfg.num_timesteps), ("size.num_timesteps", cfg.size.num_timesteps)):
        _require(value is None or value > 0, f"{name} must be > 0, got {value}")
    _require(e.num_timesteps > 0, f"env.num_timesteps must be > 0, got {e.num_timesteps}")
    _require(e.episode_length >= 1, f"env.episode_length must be >= 1, got {e.episode_length}")
    _require(e.unroll_length >= 1, f"env.unroll_length must be >= 1, got {e.unroll_length}")
    for name in ("episode_length", "unroll_length"):
        value = getattr(cfg.size, name)
        _require(value is None or value >= 1, f"size.{name} must be >= 1, got {value}")
    _require(cfg.seed >= 0, f"seed must be >= 0, got {cfg.seed}")
    _require(cfg.checkpoint_every >= 0, f"checkpoint_every must be >= 0 (0: no checkpoints), got {cfg.checkpoint_every}")
    _require(cfg.keep_checkpoints >= 1, f"keep_checkpoints must be >= 1, got {cfg.keep_checkpoints}")
    _require(cfg.num_devices is None or cfg.num_devices >= 1, f"num_devices must be >= 1 or null, got {cfg.num_devices}")


def schedule(cfg: TrainConfig) -> Schedule:
    """Derive the run's static sizes (brax's PPO layout) from a size-resolved config."""
    validate(cfg)
    s, e = cfg.size, cfg.env
    _require(s.name != "auto", "size=auto must be resolved first (lfnd_jax.config.resolve_size)")
    for name in ("num_envs", "batch_size", "num_minibatches", "num_evals", "num_eval_envs"):
        value = getattr(s, name)
        _require(value is not None and value >= 1, f"size.{name} must be >= 1, got {value}")
    unroll = s.unroll_length or e.unroll_length
    episode_length = s.episode_length or e.episode_length
    _require(unroll >= 1, f"unroll_length must be >= 1, got {unroll}")
    _require(episode_length >= 1, f"episode_length must be >= 1, got {episode_length}")
    sequences = s.batch_size * s.num_minibatches
    _require(
        sequences % s.num_envs == 0,
        f"size.num_envs ({s.num_envs}) must divide size.batch_size * size.num_minibatches ({sequences})",
    )
    num_unrolls = sequences // s.num_envs
    steps_per_iter = sequences * unroll * e.action_repeat
    budget = cfg.num_timesteps or s.num_timesteps or e.num_timesteps
    iterations = max(1, math.ceil(budget / steps_per_iter))
    num_evals = min(s.num_evals, iterations)
    iters_per_eval = math.ceil(iterations / num_evals)
    return Schedule(
        num_envs=s.num_envs,
        batch_size=s.batch_size,
        num_minibatches=s.num_minibatches,
        unroll_length=unroll,
        num_unrolls=num_unrolls,
        env_steps_per_iter=steps_per_iter,
        iters_per_eval=iters_per_eval,
        num_evals=num_evals,
        num_iterations=iters_per_eval * num_evals,
        episode_length=episode_length,
        num_eval_envs=s.num_eval_envs,
        policy_hidden_sizes=tuple(s.policy_hidden_sizes or (32, 32, 32, 32)),
        value_hidden_sizes=tuple(s.value_hidden_sizes or (256, 256, 256, 256, 256)),
    )


def group_options(group: str) -> tuple:
    """The choices of a config group (`env`, `algo`, `method`, `size`): its `conf/<group>/*.yaml`."""
    return tuple(sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml")))


def omegaconf_message(err: Exception, keys_hint: str = "python -m lfnd_jax.train --cfg job lists the keys") -> str:
    """One line from a Hydra/OmegaConf error: what went wrong and the key it concerns
    (`keys_hint` follows an unknown key)."""
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    cause = err if isinstance(err, OmegaConfBaseException) else err.__cause__
    if isinstance(cause, OmegaConfBaseException) and getattr(cause, "full_key", None):
        if isinstance(cause, (ConfigKeyError, ConfigAttributeError)):
            return f"unknown config key '{cause.full_key}' ({keys_hint})"
        return f"{cause.full_key}: {str(cause.msg).splitlines()[0]}"
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return "; ".join(lines[:2]) if lines else type(err).__name__


def compose_checked(overrides: list) -> TrainConfig:
    """The `TrainConfig` of CLI overrides composed as Hydra will (size not resolved), or a
    `ConfigError` with one line naming the bad override.

    Group choices are checked against `conf/`; sweep (`-m`) values of other keys and `hydra.*`
    overrides are left to Hydra, and only the non-sweep overrides are composed.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except HydraException as err:
        raise ConfigError(f"cannot parse the arguments: {omegaconf_message(err)}") from None
    plain = []
    for override in parsed:
        key = override.key_or_group
        if key == "hydra" or key.startswith(("hydra.", "hydra/")):
            continue
        sweep = override.is_sweep_override()
        if key in ("env", "algo", "method", "size"):
            for value in override.sweep_string_iterator() if sweep else [override.get_value_element_as_str()]:
                _one_of(value, group_options(key), key)
        if not sweep:
            plain.append(override.input_line)
    try:
        return to_train_config(compose_config(plain))
    except (HydraException, OmegaConfBaseException) as err:
        raise ConfigError(omegaconf_message(err)) from None


def check_overrides(overrides: list) -> TrainConfig:
    """The CLI's checks: `compose_checked`, validated, the demo file of a method that needs one
    found, then the size-resolved config's schedule checked; with `distributed=true`, the config
    unresolved (the schedule is checked once the processes connect)."""
    from lfnd_jax.demos import demo_file

    cfg = compose_checked(overrides)
    validate(cfg)  # all before size=auto asks jax for the backend, which takes seconds
    if cfg.method.name in DEMO_METHODS:
        demo_file(cfg.demos or cfg.env.name)
    if cfg.distributed:  # the backend must wait for the processes to connect
        return cfg
    cfg, _ = resolve_size(cfg)
    schedule(cfg)
    return cfg


def load_run_config(run_dir: Any) -> TrainConfig:
    """The resolved config a run wrote to RUN_DIR/config.yaml; `ConfigError` if there is none."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run directory {run_dir} does not exist")
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ConfigError(f"{run_dir} is not a run directory: it has no config.yaml")
    try:
        return to_train_config(OmegaConf.load(path))
    except Exception as err:  # YAML syntax, unknown keys, wrong types
        raise ConfigError(f"{path} is not a lfnd_jax run config ({omegaconf_message(err)})") from None
