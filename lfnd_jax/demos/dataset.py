"""Demonstration sets: the `Demonstrations` pytree, `.npz` load/save with validation,
returns-to-go, the flattened `DemoInstances` a trainer samples from, and `collect`.

File format (`lfnd_jax/data/DEMOS.md`), one `.npz` per set: `observations [N,T,obs]`, `actions [N,T,act]`
in [-1, 1], `rewards [N,T]`, `lengths [N]`, `noisy [N]` (ground truth, for reporting only) and
`meta` (a JSON string: env, backend, sizes, provenance). Every public name here is also
`lfnd_jax.demos.<name>`.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from lfnd_jax.demos import DemoError, demo_file
from lfnd_jax.files import write_atomic

REQUIRED = ("observations", "actions", "rewards", "lengths")


@struct.dataclass
class Demonstrations:
    """N padded trajectories; steps at t >= lengths[i] are padding and never used."""

    observations: np.ndarray  # [N, T, obs] float32
    actions: np.ndarray  # [N, T, act] float32, in [-1, 1]
    rewards: np.ndarray  # [N, T] float32 (raw env reward)
    lengths: np.ndarray  # [N] int32
    noisy: Optional[np.ndarray] = None  # [N] bool: from the immature/noisy source (reporting only)
    meta: dict = struct.field(pytree_node=False, default_factory=dict)

    @property
    def num_trajectories(self) -> int:
        return int(self.lengths.shape[0])

    def returns(self) -> np.ndarray:
        """Undiscounted return of each trajectory."""
        mask = np.arange(self.rewards.shape[1])[None, :] < self.lengths[:, None]
        return np.where(mask, self.rewards, 0.0).sum(axis=1)

    @classmethod
    def from_arrays(
        cls,
        observations: Union[np.ndarray, Sequence[np.ndarray]],
        actions: Union[np.ndarray, Sequence[np.ndarray]],
        rewards: Union[np.ndarray, Sequence[np.ndarray]],
        lengths: Optional[Sequence[int]] = None,
        noisy: Optional[Sequence[bool]] = None,
        meta: Optional[dict] = None,
        source: str = "from_arrays",
    ) -> "Demonstrations":
        """Build a set from padded arrays [N,T,...] or from lists of per-trajectory arrays [T_i,...]."""
        if isinstance(observations, (list, tuple)):
            lengths = [len(o) for o in observations] if lengths is None else lengths
            observations, actions, rewards = (_pad(x) for x in (observations, actions, rewards))
        observations, actions, rewards = (np.asarray(x, np.float32) for x in (observations, actions, rewards))
        if lengths is None and observations.ndim == 3:
            lengths = [observations.shape[1]] * observations.shape[0]
        demos = cls(
            observations=observations,
            actions=actions,
            rewards=rewards,
            lengths=np.asarray(lengths, np.int32),
            noisy=None if noisy is None else np.asarray(noisy, bool),
            meta=dict(meta or {}),
        )
        check(demos, source)
        return demos


def _pad(trajectories: Sequence[np.ndarray]) -> np.ndarray:
    arrays = [np.asarray(t, np.float32) for t in trajectories]
    out = np.zeros((len(arrays), max(len(a) for a in arrays)) + arrays[0].shape[1:], np.float32)
    for i, a in enumerate(arrays):
        out[i, : len(a)] = a
    return out


def returns_to_go(rewards: jax.Array, lengths: jax.Array, gamma: float) -> jax.Array:
    """Q_sigma(s_j, a*_j) = sum_{k=j}^{n-1} gamma^(k-j) r_k for every step j < n (Eq. 5's Q).

    The paper's sum has `r_j` inside; it means `r_k`. Padding steps (j >= n) get 0.
    """
    rewards = jnp.asarray(rewards, jnp.float32)
    mask = jnp.arange(rewards.shape[1])[None, :] < jnp.asarray(lengths)[:, None]
    rewards = rewards * mask

    def body(acc, r):
        acc = r + gamma * acc
        return acc, acc

    _, rtg = jax.lax.scan(body, jnp.zeros(rewards.shape[0]), rewards.T, reverse=True)
    return rtg.T * mask


@struct.dataclass
class DemoInstances:
    """A set's (s_j, a*_j) instances, flattened and padded to the static capacity N * T.

    The valid instances come first, in trajectory order, then zero padding (q = 0, valid =
    False), so every set of the same N and T has the same shapes: one compiled program trains on
    any of them, passed as a runtime argument, and `vmap` runs several at once. Consumers reduce
    over `valid` only; a minibatch drawn by `sample` holds valid instances only.
    """

    observations: jax.Array  # [N*T, obs]
    actions: jax.Array  # [N*T, act]
    q: jax.Array  # [N*T] discounted return-to-go, raw reward units
    valid: jax.Array  # [N*T] bool: True for the first num_valid slots
    traj_index: jax.Array  # [N*T] int32: each instance's trajectory (0 in the padding)
    steps_left: jax.Array  # [N*T] int32: n - 1 - j, steps after this one in its trajectory (0 in the padding)
    noisy: jax.Array  # [N] bool: the set's ground-truth flags; all False for a set without them
    truncated: jax.Array  # [N] bool: the trajectory ran to the episode length (cut by the time limit)
    num_trajectories: int = struct.field(pytree_node=False, default=0)

    @property
    def num_valid(self) -> jax.Array:
        """How many instances are real (int32; traced under jit)."""
        return jnp.sum(self.valid)


def instances(demos: Demonstrations, gamma: float, episode_length: Optional[int] = None) -> DemoInstances:
    """Flatten a set into its valid instances, padded to N * T, with Q precomputed for discount
    `gamma`; a trajectory of `episode_length` steps counts as truncated (None: none does)."""
    n, t = demos.rewards.shape
    q = np.asarray(returns_to_go(demos.rewards, demos.lengths, gamma))
    steps = np.arange(t)[None, :]
    valid = steps < demos.lengths[:, None]
    m = int(valid.sum())
    pad = lambda x: np.concatenate([x[valid], np.zeros((n * t - m,) + x.shape[2:], x.dtype)])
    traj_index = np.broadcast_to(np.arange(n, dtype=np.int32)[:, None], valid.shape)
    steps_left = (demos.lengths[:, None] - 1 - steps).astype(np.int32)
    truncated = np.zeros(n, bool) if episode_length is None else demos.lengths == episode_length
    return DemoInstances(
        observations=jnp.asarray(pad(demos.observations)),
        actions=jnp.asarray(pad(demos.actions)),
        q=jnp.asarray(pad(q)),
        valid=jnp.asarray(np.arange(n * t) < m),
        traj_index=jnp.asarray(pad(traj_index)),
        steps_left=jnp.asarray(pad(steps_left)),
        noisy=jnp.asarray(np.zeros(n, bool) if demos.noisy is None else demos.noisy),
        truncated=jnp.asarray(truncated),
        num_trajectories=n,
    )


def stack(sets: Sequence[DemoInstances]) -> DemoInstances:
    """Several sets' instances as one pytree with a leading set axis, for `jax.vmap` over sets in
    one program; they must have the same N and T (e.g. one env's sets of one trajectory count)."""
    shapes = [(s.num_trajectories, s.q.shape[0]) for s in sets]
    if len(set(shapes)) > 1:
        raise DemoError(f"demo sets of different shapes cannot share one program: (N, N*T) = {', '.join(map(str, shapes))}")
    return jax.tree.map(lambda *x: jnp.stack(x), *sets)


def sample(key: jax.Array, shape: tuple, valid: jax.Array) -> jax.Array:
    """Indices drawn uniformly, with replacement, among the valid instances (the first
    `valid.sum()` slots of a `DemoInstances`). The bound may be traced: `randint` draws the same
    indices for it as for the same static bound."""
    return jax.random.randint(key, shape, 0, jnp.sum(valid))


def collect(
    env,
    policy: Callable[[jax.Array, jax.Array], jax.Array],
    key: jax.Array,
    num_trajectories: int,
    episode_length: int,
    meta: Optional[dict] = None,
) -> Demonstrations:
    """Roll `policy(obs, key) -> action` (in [-1, 1], jittable) for one episode in each of
    `num_trajectories` envs and record them as a set; each trajectory stops at its first done
    and is zero-padded to `episode_length`.
    """
    from lfnd_jax.envs import eval_env

    wrapped = eval_env(env, episode_length)

    def episode(k):
        reset_key, policy_key = jax.random.split(k)
        state = wrapped.reset(reset_key)

        def step(carry, step_key):
            state, active = carry
            action = jnp.clip(policy(state.obs, step_key), -1.0, 1.0)
            nstate = wrapped.step(state, action)
            return (nstate, active & (nstate.done == 0)), (state.obs, action, nstate.reward, active)

        carry = (state, jnp.asarray(True))
        _, (obs, actions, rewards, active) = jax.lax.scan(step, carry, jax.random.split(policy_key, episode_length))
        pad = lambda x: jnp.where(active.reshape(active.shape + (1,) * (x.ndim - 1)), x, 0.0)
        return pad(obs), pad(actions), pad(rewards), active.sum()

    keys = jax.random.split(key, num_trajectories)
    obs, actions, rewards, lengths = jax.device_get(jax.jit(jax.vmap(episode))(keys))
    return Demonstrations.from_arrays(obs, actions, rewards, lengths=lengths, meta=meta, source="collect")


def save_demos(demos: Demonstrations, path: Union[str, Path]) -> Path:
    """Write a set as a compressed `.npz` in the documented format."""
    arrays = dict(
        observations=demos.observations,
        actions=demos.actions,
        rewards=demos.rewards,
        lengths=demos.lengths,
        meta=np.asarray(json.dumps(demos.meta)),
    )
    if demos.noisy is not None:
        arrays["noisy"] = demos.noisy
    data = io.BytesIO()
    np.savez_compressed(data, **arrays)
    return write_atomic(path, data.getvalue())


def digest(demos: Demonstrations) -> str:
    """sha256 of a set's content (observations, actions, rewards, lengths, `noisy`), not of its
    file: two sets with it equal trained the same, whatever their `meta` or compression."""
    h = hashlib.sha256()
    for array in (demos.observations, demos.actions, demos.rewards):
        h.update(np.ascontiguousarray(array, np.float32).tobytes())
    h.update(np.ascontiguousarray(demos.lengths, np.int32).tobytes())
    if demos.noisy is not None:
        h.update(np.ascontiguousarray(demos.noisy, bool).tobytes())
    return h.hexdigest()


def describe(demos: Demonstrations, path: Union[str, Path]) -> dict:
    """What the set file at `path` holds, in about a kilobyte: its `meta` (how it was made, each
    trajectory's return and length), its `noisy` flags, the file's size and the set's `digest`.
    Kept beside results in place of a file too large to commit (a regenerated humanoid set is
    6 MB), and to check a regenerated copy against."""
    noisy = None if demos.noisy is None else [bool(x) for x in demos.noisy]
    return dict(demos.meta, file=Path(path).name, bytes=Path(path).stat().st_size, digest=digest(demos), noisy=noisy)


def load_demos(
    name_or_path: Union[str, Path],
    obs_size: Optional[int] = None,
    action_size: Optional[int] = None,
    max_length: Optional[int] = None,
) -> Demonstrations:
    """Load the shipped set of an env (by name) or a user's `.npz` file, validated.

    Pass the env's `obs_size`, `action_size` and episode length to check compatibility too.
    """
    path = demo_file(name_or_path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as err:  # any unreadable file: not a zip, truncated, pickled objects...
        raise DemoError(f"{path}: cannot read as a .npz demonstration file ({type(err).__name__}: {err})") from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise DemoError(f"{path}: missing field(s) {', '.join(missing)}; expected {', '.join(REQUIRED)}")
    try:
        meta = json.loads(str(arrays["meta"])) if "meta" in arrays else {}
    except json.JSONDecodeError as err:
        raise DemoError(f"{path}: field 'meta' is not valid JSON ({err})") from None
    demos = Demonstrations(
        observations=arrays["observations"],
        actions=arrays["actions"],
        rewards=arrays["rewards"],
        lengths=arrays["lengths"],
        noisy=arrays.get("noisy"),
        meta=meta,
    )
    check(demos, str(path), obs_size, action_size, max_length)
    return Demonstrations(
        observations=demos.observations.astype(np.float32),
        actions=demos.actions.astype(np.float32),
        rewards=demos.rewards.astype(np.float32),
        lengths=demos.lengths.astype(np.int32),
        noisy=None if demos.noisy is None else demos.noisy.astype(bool),
        meta=meta,
    )


def check(
    demos: Demonstrations,
    source: str,
    obs_size: Optional[int] = None,
    action_size: Optional[int] = None,
    max_length: Optional[int] = None,
) -> None:
    """Raise `DemoError` naming `source` and the field for the first problem found."""

    def fail(field: str, expected: str, found) -> None:
        raise DemoError(f"{source}: field '{field}': expected {expected}, found {found}")

    for name, rank in (("observations", 3), ("actions", 3), ("rewards", 2), ("lengths", 1)):
        value = np.asarray(getattr(demos, name))
        if value.ndim != rank:
            fail(name, f"rank {rank}", f"shape {value.shape}")
    n, t, _ = demos.observations.shape
    if n == 0:
        fail("observations", "at least one trajectory", "an empty set")
    if demos.actions.shape[:2] != (n, t):
        fail("actions", f"leading shape {(n, t)}", f"shape {demos.actions.shape}")
    if demos.rewards.shape != (n, t):
        fail("rewards", f"shape {(n, t)}", f"shape {demos.rewards.shape}")
    if demos.lengths.shape != (n,):
        fail("lengths", f"shape {(n,)}", f"shape {demos.lengths.shape}")
    if demos.noisy is not None and np.asarray(demos.noisy).shape != (n,):
        fail("noisy", f"shape {(n,)}", f"shape {np.asarray(demos.noisy).shape}")
    if obs_size is not None and demos.observations.shape[2] != obs_size:
        fail("observations", f"obs size {obs_size} (the env's)", demos.observations.shape[2])
    if action_size is not None and demos.actions.shape[2] != action_size:
        fail("actions", f"action size {action_size} (the env's)", demos.actions.shape[2])
    lengths = np.asarray(demos.lengths)
    if not np.issubdtype(lengths.dtype, np.integer):
        fail("lengths", "integers", lengths.dtype)
    if (lengths < 1).any() or (lengths > t).any():
        bad = int(np.flatnonzero((lengths < 1) | (lengths > t))[0])
        fail("lengths", f"1 <= length <= {t} (the padded T)", f"lengths[{bad}] = {lengths[bad]}")
    if max_length is not None and (lengths > max_length).any():
        fail("lengths", f"<= {max_length} (the episode length)", f"max {lengths.max()}")
    valid = np.arange(t)[None, :] < lengths[:, None]
    for name in ("observations", "actions", "rewards"):
        value = np.asarray(getattr(demos, name))[valid]
        if not np.issubdtype(value.dtype, np.floating):
            fail(name, "floating-point values", value.dtype)
        if not np.isfinite(value).all():
            fail(name, "finite values", f"{int((~np.isfinite(value)).sum())} non-finite")
    actions = np.asarray(demos.actions)[valid]
    if np.abs(actions).max() > 1.0:
        fail("actions", "values in [-1, 1]", f"max |a| = {np.abs(actions).max():.4g}")
