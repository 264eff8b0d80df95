"""Throughput baseline: brax's own PPO (`brax.training.agents.ppo.train`) on a Brax env.

Runs brax's reference PPO with the same settings our LfND/PPO trainer uses, so the two
can be compared on the same machine, and reports env steps/s as JSON.

Usage (plain key=value arguments, no Hydra)::

    python -m benchmarks.brax_ppo env=walker2d num_envs=2048 batch_size=1024 \\
        num_minibatches=32 unroll_length=20 num_updates_per_batch=8 num_timesteps=3e6 \\
        out=brax_ppo_walker2d.json

`python -m benchmarks.brax_ppo help` lists every key with its default.

Timing. brax calls `progress_fn(num_steps, metrics)` after each eval: once at step 0
before any training (the initial eval, only when num_evals > 1), then after each of the
`max(num_evals - 1, 1)` training epochs. We time-stamp every call, and count the time
jax spends tracing/lowering/compiling (jax.monitoring) between calls. Reported:

* `time_to_first_progress_s`: start of `ppo.train` to the first call with num_steps > 0,
  i.e. env reset + initial eval + compile + the first training epoch + one eval;
* `time_to_initial_eval_s`: start of `ppo.train` to the step-0 call (if any);
* `time_to_steady_s`: start of `ppo.train` to the start of the steady window (below);
* `sps_after_first_progress`: env steps / wall time from the first to the last training
  call (includes eval time);
* `steady_sps`: the same over the longest final run of intervals in which compilation
  took <= `steady_compile_frac` of the wall time. On jax >= 0.8 (jit-based pmap) brax
  compiles its training epoch a second time for epoch 2 and its eval for the second
  eval, so the interval after the first training call is normally excluded: with
  num_evals=5 the steady figure spans the last 2 epochs (use num_evals >= 4);
* `brax_training_sps_steady` / `brax_training_sps_after_first_progress`: the same steps
  over brax's own `training/walltime` (training-epoch time only, no eval), plus brax's
  per-epoch `training/sps` (`brax_training_sps_per_epoch`; the first includes compile);
* `intervals`: per-interval steps, wall time, SPS, compile seconds;
* `eval_returns`: brax's eval/episode_reward (+ std, episode length) at each call.

Note that brax rounds the budget up: each epoch runs
ceil(num_timesteps / ((num_evals-1) * batch_size * unroll_length * num_minibatches))
training steps, so the steps actually run (`total_env_steps`) can exceed num_timesteps.

jax compatibility. brax 0.14.2 calls `jax.device_put_replicated`, which jax removed
from its public namespace in 0.10. Before importing brax's PPO we restore it (and
`jax.device_put_sharded`) from `jax._src.api` if it is still there, otherwise with a
small implementation on `jax.device_put` (`compat=fallback` forces the latter;
`compat=matched` also avoids the second compile, see `install_jax_compat`).
"""

from __future__ import annotations

import functools
import json
import math
import platform
import sys
import time
import traceback
from collections.abc import Sequence
from typing import Any, Callable, Dict, List, Optional

from lfnd_jax.files import write_atomic

# ---------------------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------------------

# Defaults match our trainer's walker2d PPO settings (lfnd_jax/conf/env/walker2d.yaml and
# the algo config) and brax's default network sizes.
DEFAULTS: Dict[str, Any] = {
    "env": "walker2d",
    "backend": "mjx",
    "num_timesteps": 3_000_000,
    "num_envs": 2048,
    "batch_size": 1024,
    "num_minibatches": 32,
    "unroll_length": 20,
    "num_updates_per_batch": 8,
    "episode_length": 1000,
    "action_repeat": 1,
    "discounting": 0.99,
    "learning_rate": 3e-4,
    "entropy_cost": 1e-3,
    "reward_scaling": 1.0,
    "clipping_epsilon": 0.2,
    "gae_lambda": 0.95,
    "vf_loss_coefficient": 0.5,
    "normalize_advantage": True,
    "normalize_observations": True,
    "max_grad_norm": None,
    "num_resets_per_eval": 0,
    "num_evals": 5,
    "num_eval_envs": 128,
    "deterministic_eval": False,
    "seed": 0,
    "policy_hidden_layer_sizes": (32, 32, 32, 32),
    "value_hidden_layer_sizes": (256, 256, 256, 256, 256),
    # Our trainer is single-device; brax would otherwise pmap over every local device.
    # `max_devices_per_host=none` gives brax's default (all local devices).
    "max_devices_per_host": 1,
    "out": None,
    # How to restore jax.device_put_replicated/_sharded: auto | private | fallback |
    # matched (see install_jax_compat).
    "compat": "auto",
    # A progress interval counts as steady state when compilation took at most this
    # fraction of its wall time (see _summarise).
    "steady_compile_frac": 0.02,
}

# Keys whose value may be `none`, and the type of their non-None value.
_OPTIONAL_TYPES = {"max_grad_norm": float, "max_devices_per_host": int, "out": str}
_INT_KEYS = {k for k, v in DEFAULTS.items() if isinstance(v, int) and not isinstance(v, bool)}
_FLOAT_KEYS = {k for k, v in DEFAULTS.items() if isinstance(v, float)}
_BOOL_KEYS = {k for k, v in DEFAULTS.items() if isinstance(v, bool)}
_TUPLE_KEYS = {k for k, v in DEFAULTS.items() if isinstance(v, tuple)}
_COMPAT_MODES = ("auto", "private", "fallback", "matched")


class UsageError(ValueError):
    pass


def _parse_int(key: str, text: str) -> int:
    try:
        value = float(text)  # accepts 3e6, 3000000, 3_000_000
    except ValueError:
        raise UsageError(f"{key}={text!r}: expected an integer") from None
    if not math.isfinite(value) or value != int(value):
        raise UsageError(f"{key}={text!r}: expected an integer")
    return int(value)


def _parse_bool(key: str, text: str) -> bool:
    t = text.strip().lower()
    if t in ("1", "true", "yes", "on", "t", "y"):
        return True
    if t in ("0", "false", "no", "off", "f", "n"):
        return False
    raise UsageError(f"{key}={text!r}: expected true/false")


def _parse_value(key: str, text: str) -> Any:
    if key in _OPTIONAL_TYPES and text.strip().lower() in ("none", "null", ""):
        return None
    if key in _OPTIONAL_TYPES:
        typ = _OPTIONAL_TYPES[key]
        if typ is int:
            return _parse_int(key, text)
        if typ is float:
            try:
                return float(text)
            except ValueError:
                raise UsageError(f"{key}={text!r}: expected a number or none") from None
        return text
    if key in _BOOL_KEYS:
        return _parse_bool(key, text)
    if key in _INT_KEYS:
        return _parse_int(key, text)
    if key in _FLOAT_KEYS:
        try:
            return float(text)
        except ValueError:
            raise UsageError(f"{key}={text!r}: expected a number") from None
    if key in _TUPLE_KEYS:
        parts = [p for p in text.strip("()[] ").replace(" ", "").split(",") if p]
        if not parts:
            raise UsageError(f"{key}={text!r}: expected comma-separated layer sizes, e.g. 32,32")
        return tuple(_parse_int(key, p) for p in parts)
    return text


def parse_args(argv: Sequence[str]) -> Dict[str, Any]:
    cfg = dict(DEFAULTS)
    for arg in argv:
        if arg in ("help", "-h", "--help"):
            raise UsageError("help")
        arg = arg[2:] if arg.startswith("--") else arg
        if "=" not in arg:
            raise UsageError(f"bad argument {arg!r}: expected key=value")
        key, text = arg.split("=", 1)
        key = key.strip().replace("-", "_")
        if key not in DEFAULTS:
            raise UsageError(f"unknown key {key!r}; valid keys: {', '.join(DEFAULTS)}")
        cfg[key] = _parse_value(key, text)
    if cfg["compat"] not in _COMPAT_MODES:
        raise UsageError(f"compat={cfg['compat']!r}: one of {', '.join(_COMPAT_MODES)}")
    for key in ("num_envs", "batch_size", "num_minibatches", "unroll_length",
                "num_updates_per_batch", "num_timesteps", "num_eval_envs", "episode_length",
                "action_repeat"):
        if cfg[key] <= 0:
            raise UsageError(f"{key} must be positive, got {cfg[key]}")
    if (cfg["batch_size"] * cfg["num_minibatches"]) % cfg["num_envs"]:
        raise UsageError(
            "brax requires batch_size * num_minibatches to be divisible by num_envs "
            f"({cfg['batch_size']} * {cfg['num_minibatches']} vs {cfg['num_envs']})")
    return cfg


def usage() -> str:
    lines = ["usage: python -m benchmarks.brax_ppo [key=value ...]", "keys (default):"]
    for k, v in DEFAULTS.items():
        shown = ",".join(map(str, v)) if isinstance(v, tuple) else v
        lines.append(f"  {k}={shown}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# jax compatibility shim for brax 0.14.2 on jax >= 0.10
# ---------------------------------------------------------------------------------------

# Mesh axis names of the replicated arrays. jax's own (now private) functions use these;
# `compat=matched` uses brax PPO's pmap axis name instead (see install_jax_compat).
_REPLICATED_AXIS = "_device_put_replicated"
_SHARDED_AXIS = "_device_put_sharded"


def _brax_pmap_axis_name() -> str:
    mod = sys.modules.get("brax.training.agents.ppo.train")
    return getattr(mod, "_PMAP_AXIS_NAME", "i")


def _stacked_sharding(devices, axis_name: str):
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(list(devices)), (axis_name,))
    return NamedSharding(mesh, PartitionSpec(axis_name))


def fallback_device_put_replicated(x: Any, devices: Sequence[Any],
                                   axis_name: Optional[str] = _REPLICATED_AXIS) -> Any:
    """`jax.device_put_replicated` on public APIs: each leaf stacked len(devices) times
    along a new leading axis, sharded one slice per device (as pmap expects).
    `axis_name=None` names the mesh axis after brax PPO's pmap axis."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    if not isinstance(devices, Sequence) or not devices:
        raise ValueError("`devices` argument to `device_put_replicated must be "
                         "a non-empty sequence.")
    n = len(devices)
    sharding = _stacked_sharding(devices, axis_name or _brax_pmap_axis_name())

    def put(leaf):
        if isinstance(leaf, np.ndarray):
            stacked = np.stack([leaf] * n)
        else:
            stacked = jnp.stack([jnp.asarray(leaf)] * n)
        return jax.device_put(stacked, sharding)

    return jax.tree_util.tree_map(put, x)


def fallback_device_put_sharded(shards: Sequence[Any], devices: Sequence[Any],
                                axis_name: Optional[str] = _SHARDED_AXIS) -> Any:
    """`jax.device_put_sharded` on public APIs: the shards stacked leaf-wise along a new
    leading axis, slice i on devices[i]."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    if not isinstance(shards, Sequence):
        raise TypeError("device_put_sharded `shards` input must be a sequence; "
                        f"got {type(shards)}")
    if len(shards) != len(devices):
        raise ValueError(f"len(shards) = {len(shards)} must equal "
                         f"len(devices) = {len(devices)}.")
    sharding = _stacked_sharding(devices, axis_name or _brax_pmap_axis_name())

    def put(*xs):
        if all(isinstance(v, np.ndarray) for v in xs):
            stacked = np.stack(xs)
        else:
            stacked = jnp.stack([jnp.asarray(v) for v in xs])
        return jax.device_put(stacked, sharding)

    return jax.tree_util.tree_map(put, *shards)


_FALLBACKS: Dict[str, Callable[..., Any]] = {
    "device_put_replicated": fallback_device_put_replicated,
    "device_put_sharded": fallback_device_put_sharded,
}


def install_jax_compat(mode: str = "auto") -> Dict[str, str]:
    """Make `jax.device_put_replicated` / `jax.device_put_sharded` available to brax.

    auto: keep jax's public function if it exists, else take `jax._src.api`'s, else the
      fallback (jax.device_put of the stacked leaves);
    private: like auto, but fail rather than fall back;
    fallback: always the fallback (to test it), same mesh axis names as jax's;
    matched: the fallback with the mesh axis named after brax PPO's pmap axis ('i').
      Under jax's jit-based pmap (jax >= 0.8), arrays on a mesh with another axis name
      (jax's own functions use '_device_put_replicated') miss the compile cache of the
      pmapped training epoch, so brax compiles it twice (epochs 1 and 2); this avoids it.
    Returns {name: where it came from}."""
    import warnings

    import jax

    try:
        from jax._src import api as _private_api
    except Exception:  # pragma: no cover - jax layout changed
        _private_api = None

    source: Dict[str, str] = {}
    for name, fallback in _FALLBACKS.items():
        if mode in ("auto", "private"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                try:
                    getattr(jax, name)  # still public (maybe deprecated): leave it
                    source[name] = "jax"
                    continue
                except AttributeError:
                    pass
            fn = getattr(_private_api, name, None) if _private_api is not None else None
            if fn is not None:
                setattr(jax, name, fn)
                source[name] = "jax._src.api"
                continue
            if mode == "private":
                raise RuntimeError(f"jax {jax.__version__} has no {name} in jax._src.api")
        if mode == "matched":
            setattr(jax, name, functools.partial(fallback, axis_name=None))
            source[name] = "fallback (jax.device_put + stack), mesh axis = brax pmap axis"
        else:
            setattr(jax, name, fallback)
            source[name] = "fallback (jax.device_put + stack)"
    return source


class CompileClock:
    """Accumulates jax's compile-time events (jax.monitoring), to tell which progress
    intervals include (re)compilation."""

    EVENTS = {
        "/jax/core/compile/jaxpr_trace_duration": "trace_s",
        "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
        "/jax/core/compile/backend_compile_duration": "backend_compile_s",
    }

    def __init__(self) -> None:
        self.total = {v: 0.0 for v in self.EVENTS.values()}
        self.backend_compiles = 0
        self.active = False

    def install(self) -> None:
        try:
            import jax.monitoring

            jax.monitoring.register_event_duration_secs_listener(self._on_event)
            self.active = True
        except Exception:  # pragma: no cover - monitoring API changed
            self.active = False

    def _on_event(self, event: str, duration: float, **_: Any) -> None:
        key = self.EVENTS.get(event)
        if key is not None:
            self.total[key] += float(duration)
            if key == "backend_compile_s":
                self.backend_compiles += 1

    def snapshot(self) -> Dict[str, float]:
        snap: Dict[str, float] = dict(self.total)
        snap["compile_s"] = sum(self.total.values())
        snap["backend_compiles"] = self.backend_compiles
        return snap


# ---------------------------------------------------------------------------------------
# Benchmark
# ---------------------------------------------------------------------------------------


def _to_jsonable(v: Any) -> Any:
    import numpy as np

    if isinstance(v, dict):
        return {str(k): _to_jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_to_jsonable(x) for x in v]
    if isinstance(v, (str, bool)) or v is None:
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else str(v)
    try:
        arr = np.asarray(v)
    except Exception:
        return str(v)
    if arr.dtype.kind in "fiub":
        if arr.size == 1:
            x = arr.reshape(()).item()
            return x if not isinstance(x, float) or math.isfinite(x) else str(x)
        return [_to_jsonable(x) for x in arr.tolist()]
    return str(v)


def _versions() -> Dict[str, Optional[str]]:
    from importlib import metadata

    out: Dict[str, Optional[str]] = {"python": platform.python_version()}
    for dist in ("jax", "jaxlib", "brax", "mujoco", "mujoco-mjx", "flax", "optax"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _device_info() -> Dict[str, Any]:
    import jax

    devs = jax.devices()
    return {
        "device_kind": devs[0].device_kind,
        "platform": devs[0].platform,
        "default_backend": jax.default_backend(),
        "device_count": jax.device_count(),
        "local_device_count": jax.local_device_count(),
        "process_count": jax.process_count(),
    }


def _brax_schedule(cfg: Dict[str, Any], devices_used: int) -> Dict[str, int]:
    """The step accounting brax's ppo.train does (to report what will actually run)."""
    per_train_step = (cfg["batch_size"] * cfg["unroll_length"] * cfg["num_minibatches"]
                      * cfg["action_repeat"])
    epochs = max(cfg["num_evals"] - 1, 1)
    resets = max(cfg["num_resets_per_eval"], 1)
    steps_per_epoch_calls = math.ceil(cfg["num_timesteps"] / (epochs * per_train_step * resets))
    return {
        "devices_used": devices_used,
        "env_steps_per_training_step": per_train_step,
        "training_steps_per_epoch": steps_per_epoch_calls,
        "num_training_epochs": epochs * resets,
        "env_steps_per_epoch": steps_per_epoch_calls * per_train_step * resets,
        "expected_total_env_steps": epochs * resets * steps_per_epoch_calls * per_train_step,
    }


_EVAL_KEYS = ("eval/episode_reward", "eval/episode_reward_std", "eval/avg_episode_length",
              "eval/epoch_eval_time", "eval/sps")


def _summarise(calls: List[Dict[str, Any]], train_wall_s: Optional[float],
               compile_frac: float = 0.02) -> Dict[str, Any]:
    """Derive the timing figures from the time-stamped progress calls.

    Intervals between consecutive training progress calls (num_steps > 0) are "clean"
    when jax spent at most `compile_frac` of the interval compiling; `steady_*` figures
    cover the longest run of clean intervals that ends at the last call. (Under jax's
    jit-based pmap, brax compiles its training epoch again for epoch 2, and its eval
    again for the second eval, so the first interval is usually not clean.)"""
    res: Dict[str, Any] = {
        "time_to_initial_eval_s": None,
        "time_to_first_progress_s": None,
        "first_progress_step": None,
        "steady_sps": None,
        "steady_from_step": None,
        "time_to_steady_s": None,
        "steady_env_steps": None,
        "steady_wall_s": None,
        "steady_intervals": 0,
        "brax_training_sps_steady": None,
        "sps_after_first_progress": None,
        "brax_training_sps_after_first_progress": None,
        "brax_training_sps_per_epoch": [],
        "intervals": [],
        "total_env_steps": calls[-1]["step"] if calls else None,
        "overall_sps": None,
        "steady_note": None,
    }
    init = [c for c in calls if c["step"] == 0]
    train = [c for c in calls if c["step"] > 0]
    if init:
        res["time_to_initial_eval_s"] = init[0]["t_s"]
    if not train:
        res["steady_note"] = "no training progress call"
        return res
    first = train[0]
    res["time_to_first_progress_s"] = first["t_s"]
    res["first_progress_step"] = first["step"]
    res["brax_training_sps_per_epoch"] = [c.get("training/sps") for c in train]
    if train_wall_s:
        res["overall_sps"] = train[-1]["step"] / train_wall_s

    def window(a: Dict[str, Any], b: Dict[str, Any]) -> Dict[str, Any]:
        steps, dt = b["step"] - a["step"], b["t_s"] - a["t_s"]
        w = {"from_step": a["step"], "to_step": b["step"], "env_steps": steps, "wall_s": dt,
             "sps": steps / dt if dt > 0 else None, "brax_training_sps": None}
        w0, w1 = a.get("training/walltime"), b.get("training/walltime")
        if isinstance(w0, (int, float)) and isinstance(w1, (int, float)) and w1 > w0:
            w["brax_training_sps"] = steps / (w1 - w0)
        return w

    for a, b in zip(train, train[1:]):
        w = window(a, b)
        comp = b.get("interval_compile_s")
        w["compile_s"] = comp
        w["backend_compiles"] = b.get("interval_backend_compiles")
        w["clean"] = comp is not None and w["wall_s"] > 0 and comp <= compile_frac * w["wall_s"]
        res["intervals"].append(w)

    if len(train) < 2:
        res["steady_note"] = "only one training progress call (raise num_evals to >= 4)"
        return res
    after_first = window(train[0], train[-1])
    res["sps_after_first_progress"] = after_first["sps"]
    res["brax_training_sps_after_first_progress"] = after_first["brax_training_sps"]

    k = len(res["intervals"])
    while k > 0 and res["intervals"][k - 1]["clean"]:
        k -= 1
    n_clean = len(res["intervals"]) - k
    if n_clean == 0:
        res["steady_note"] = ("every interval between training progress calls included "
                              "compilation; raise num_evals (or num_timesteps)")
        return res
    steady = window(train[k], train[-1])
    res.update(steady_sps=steady["sps"], steady_from_step=steady["from_step"],
               time_to_steady_s=train[k]["t_s"],
               steady_env_steps=steady["env_steps"], steady_wall_s=steady["wall_s"],
               steady_intervals=n_clean, brax_training_sps_steady=steady["brax_training_sps"])
    if k > 0:
        res["steady_note"] = (f"skipped {k} interval(s) after the first progress call that "
                              "included compilation")
    return res


def run(cfg: Dict[str, Any], result: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """Run the benchmark, filling `result` (also on failure, as far as it got)."""
    result = {} if result is None else result
    t_proc = time.perf_counter()
    compat = install_jax_compat(cfg["compat"])

    import jax
    from brax import envs as brax_envs
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    devices_used = jax.local_device_count()
    if cfg["max_devices_per_host"]:
        devices_used = min(devices_used, cfg["max_devices_per_host"])
    if cfg["num_envs"] % (devices_used * jax.process_count()):
        raise UsageError(f"num_envs={cfg['num_envs']} not divisible by {devices_used} devices")

    result.update({
        "benchmark": "brax_ppo",
        "settings": {k: v for k, v in cfg.items() if k != "out"},
        "device": _device_info(),
        "versions": _versions(),
        "jax_compat": compat,
        "schedule": _brax_schedule(cfg, devices_used),
        "argv": sys.argv[1:],
    })

    t0 = time.perf_counter()
    env = brax_envs.get_environment(cfg["env"], backend=cfg["backend"])
    result["env_make_s"] = time.perf_counter() - t0
    result["env_info"] = {"observation_size": _to_jsonable(env.observation_size),
                          "action_size": int(env.action_size)}

    network_factory = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(cfg["policy_hidden_layer_sizes"]),
        value_hidden_layer_sizes=tuple(cfg["value_hidden_layer_sizes"]),
    )

    calls: List[Dict[str, Any]] = []
    result["progress"] = calls
    t_train: List[float] = []
    clock = CompileClock()
    clock.install()
    last_snap: List[Dict[str, float]] = []

    def progress_fn(num_steps, metrics):
        now = time.perf_counter()
        t = now - t_train[0]
        snap = clock.snapshot() if clock.active else None
        rec: Dict[str, Any] = {"step": int(num_steps), "t_s": t}
        if snap is not None:
            prev = last_snap[-1]
            rec["interval_compile_s"] = snap["compile_s"] - prev["compile_s"]
            rec["interval_backend_compiles"] = snap["backend_compiles"] - prev["backend_compiles"]
            rec["cumulative_compile_s"] = snap["compile_s"] - last_snap[0]["compile_s"]
            last_snap.append(snap)
        m = _to_jsonable(dict(metrics))
        for k in ("training/sps", "training/walltime", *_EVAL_KEYS):
            if k in m:
                rec[k] = m[k]
        if calls and rec["step"] > calls[-1]["step"]:
            dt = t - calls[-1]["t_s"]
            rec["interval_sps"] = (rec["step"] - calls[-1]["step"]) / dt if dt > 0 else None
        rec["metrics"] = m
        calls.append(rec)
        parts = [f"step={rec['step']}", f"t={t:.1f}s"]
        if "eval/episode_reward" in rec:
            parts.append(f"eval_return={rec['eval/episode_reward']:.2f}")
        if isinstance(rec.get("training/sps"), (int, float)):
            parts.append(f"brax_training_sps={rec['training/sps']:.0f}")
        if isinstance(rec.get("interval_sps"), (int, float)):
            parts.append(f"interval_sps={rec['interval_sps']:.0f}")
        if "interval_compile_s" in rec:
            parts.append(f"compile_since_last={rec['interval_compile_s']:.1f}s")
        print("[brax_ppo] progress " + " ".join(parts), file=sys.stderr, flush=True)

    train_kwargs = dict(
        environment=env,
        num_timesteps=cfg["num_timesteps"],
        max_devices_per_host=cfg["max_devices_per_host"],
        num_envs=cfg["num_envs"],
        episode_length=cfg["episode_length"],
        action_repeat=cfg["action_repeat"],
        learning_rate=cfg["learning_rate"],
        entropy_cost=cfg["entropy_cost"],
        discounting=cfg["discounting"],
        unroll_length=cfg["unroll_length"],
        batch_size=cfg["batch_size"],
        num_minibatches=cfg["num_minibatches"],
        num_updates_per_batch=cfg["num_updates_per_batch"],
        num_resets_per_eval=cfg["num_resets_per_eval"],
        normalize_observations=cfg["normalize_observations"],
        reward_scaling=cfg["reward_scaling"],
        clipping_epsilon=cfg["clipping_epsilon"],
        gae_lambda=cfg["gae_lambda"],
        max_grad_norm=cfg["max_grad_norm"],
        normalize_advantage=cfg["normalize_advantage"],
        vf_loss_coefficient=cfg["vf_loss_coefficient"],
        network_factory=network_factory,
        seed=cfg["seed"],
        num_evals=cfg["num_evals"],
        num_eval_envs=cfg["num_eval_envs"],
        deterministic_eval=cfg["deterministic_eval"],
        progress_fn=progress_fn,
    )

    last_snap.append(clock.snapshot())
    t_train.append(time.perf_counter())
    try:
        ppo.train(**train_kwargs)
    finally:
        train_wall_s = time.perf_counter() - t_train[0]
        result["train_wall_s"] = train_wall_s
        result["total_wall_s"] = time.perf_counter() - t_proc
        result["compile_clock"] = clock.active
        if clock.active:
            end = clock.snapshot()
            result["compile_total"] = {k: end[k] - last_snap[0][k] for k in end}
        result.update(_summarise(calls, train_wall_s, cfg["steady_compile_frac"]))
        result["eval_returns"] = [
            {"step": c["step"], "t_s": c["t_s"],
             **{k: c[k] for k in ("eval/episode_reward", "eval/episode_reward_std",
                                  "eval/avg_episode_length") if k in c}}
            for c in calls
        ]
    return result


def _fmt(x: Any, spec: str = ".0f", unit: str = "") -> str:
    return format(x, spec) + unit if isinstance(x, (int, float)) else "n/a"


def summary_line(r: Dict[str, Any]) -> str:
    s = r["settings"]
    final = r["eval_returns"][-1].get("eval/episode_reward") if r.get("eval_returns") else None
    return (
        f"brax_ppo env={s['env']} backend={s['backend']} device={r['device']['device_kind']!r}"
        f" jax={r['versions']['jax']} brax={r['versions']['brax']}"
        f" num_envs={s['num_envs']} steps={r.get('total_env_steps')}"
        f" first_progress={_fmt(r.get('time_to_first_progress_s'), '.1f', 's')}"
        f" time_to_steady={_fmt(r.get('time_to_steady_s'), '.1f', 's')}"
        f" steady_sps={_fmt(r.get('steady_sps'))}"
        f" (from_step={r.get('steady_from_step')}, {r.get('steady_intervals')} intervals)"
        f" brax_training_sps={_fmt(r.get('brax_training_sps_steady'))}"
        f" sps_after_first={_fmt(r.get('sps_after_first_progress'))}"
        f" overall_sps={_fmt(r.get('overall_sps'))}"
        f" wall={_fmt(r.get('train_wall_s'), '.1f', 's')}"
        f" final_eval_return={_fmt(final, '.2f')}"
    )


def _write(path: Optional[str], result: Dict[str, Any]) -> None:
    if not path:
        return
    write_atomic(path, json.dumps(_to_jsonable(result), indent=2) + "\n")


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        cfg = parse_args(argv)
    except UsageError as e:
        if str(e) == "help":
            print(usage())
            return 0
        print(f"error: {e}\n{usage()}", file=sys.stderr)
        return 2

    result: Dict[str, Any] = {"benchmark": "brax_ppo",
                              "settings": {k: v for k, v in cfg.items() if k != "out"}}
    try:
        run(cfg, result)
    except Exception as e:  # write what we have (progress so far), then fail loudly
        result["error"] = f"{type(e).__name__}: {e}"
        result["traceback"] = traceback.format_exc()
        _write(cfg["out"], result)
        print(f"error: {type(e).__name__}: {e}", file=sys.stderr)
        raise
    _write(cfg["out"], result)
    print(summary_line(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
