"""Runs that survive: checkpoints and exact resume, the non-finite guard, TensorBoard, evaluate, render."""

import base64
import dataclasses
import json
import shutil
import struct
import zlib
from html.parser import HTMLParser
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from overrides import PENDULUM, SHIPPED_DEMOS
from faults import NaNRewardWrapper

from lfnd_jax import checkpoint, compose_config, evaluate, render
from lfnd_jax import host_loop
from lfnd_jax import train as cli
from lfnd_jax.config import ConfigError, load_run_config
from lfnd_jax.trainer import TrainState

# 16 iterations of 320 steps in 4 chunks of 4: checkpoints at iterations 4, 8, 12, 16.
OVERRIDES = PENDULUM + [SHIPPED_DEMOS, "num_timesteps=4e3"]


class Interrupt(Exception):
    pass


def stop_after(chunks: int):
    def on_eval(e, state, evaluation):
        if e + 1 == chunks:
            raise Interrupt

    return on_eval


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same run three ways: uninterrupted; stopped after 2 of 4 chunks; that one resumed."""
    root = tmp_path_factory.mktemp("runs")
    cfg = compose_config(OVERRIDES)
    full, cut = root / "full", root / "cut"
    host_loop.run(cfg, full, log=lambda line: None)
    with pytest.raises(Interrupt):
        host_loop.run(cfg, cut, log=lambda line: None, on_eval=stop_after(2))
    steps_at_interrupt = checkpoint.manager(cut).all_steps()
    lines = []
    host_loop.run(load_run_config(cut), cut, log=lines.append, resume=True)
    return full, cut, steps_at_interrupt, lines


def test_resumed_run_matches_uninterrupted_run_bitwise(runs):
    full, cut, steps_at_interrupt, lines = runs
    assert steps_at_interrupt == [4, 8]
    assert any(line.startswith(f"resumed from {cut / 'checkpoints' / '8'} (2/4 evals done)") for line in lines), lines
    assert (cut / "metrics.csv").read_bytes() == (full / "metrics.csv").read_bytes()
    assert (cut / "final_params.msgpack").read_bytes() == (full / "final_params.msgpack").read_bytes()
    evals = [json.loads((d / "summary.json").read_text())["evals"] for d in (full, cut)]
    for a, b in zip(*evals):
        assert (a["eval_return"], a["eval_return_std"]) == (b["eval_return"], b["eval_return_std"])
    assert checkpoint.manager(cut).all_steps() == [12, 16]  # keep_checkpoints=2
    assert (full / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_checkpoint_holds_the_whole_train_state(runs):
    full, *_ = runs
    step, raw = checkpoint.restore_raw(full)
    assert step == 16 and int(raw["iteration"]) == 16
    assert set(raw) == {f.name for f in dataclasses.fields(TrainState)}
    assert raw["key"].dtype == np.uint32 and raw["env_state"]["obs"].shape == (16, 4)


def event_tags(tb_dir: Path) -> set:
    """Scalar tags in TensorBoard event files (TFRecord framing, tensorboardX protos)."""
    from tensorboardX.proto import event_pb2

    tags = set()
    for path in tb_dir.glob("events.out.tfevents.*"):
        data = path.read_bytes()
        while data:
            (length,) = struct.unpack("<Q", data[:8])
            event = event_pb2.Event.FromString(data[12 : 12 + length])
            tags.update(v.tag for v in event.summary.value)
            data = data[16 + length :]
    return tags


def test_tensorboard_scalars(runs):
    full, *_ = runs
    tags = event_tags(full / "tb")
    assert {"train/loss_total", "train/approx_kl", "eval/eval_return", "time/sps"} <= tags, tags


def test_tensorboard_gets_finite_values_only():
    """A NaN (`train_episode_return` of an iteration in which no episode ended) stays in
    metrics.csv; TensorBoard gets the row's other metrics."""

    class Writer:
        def __init__(self):
            self.scalars = []

        def add_scalar(self, tag, value, step):
            self.scalars.append((tag, value, step))

        def flush(self):
            pass

    writer = Writer()
    rows = [
        {"iteration": 1, "env_steps": 320, "loss_total": 2.5, "train_episode_return": float("nan"), "eval_return": ""},
        {"iteration": 2, "env_steps": 640, "loss_total": 1.5, "train_episode_return": 7.0, "eval_return": 9.0},
    ]
    host_loop._log_scalars(writer, rows, {"env_steps": 640, "sps": 100.0, "train_time": 6.4})
    assert writer.scalars == [
        ("train/loss_total", 2.5, 320),
        ("train/loss_total", 1.5, 640),
        ("train/train_episode_return", 7.0, 640),
        ("eval/eval_return", 9.0, 640),
        ("time/sps", 100.0, 640),
        ("time/train_time", 6.4, 640),
    ]


def test_fresh_run_refuses_a_directory_with_checkpoints(runs):
    full, *_ = runs
    with pytest.raises(ConfigError, match="already holds checkpoints: continue that run with resume="):
        host_loop.run(compose_config(OVERRIDES), full)


def test_resume_refuses_an_incompatible_checkpoint(runs, tmp_path):
    full, *_ = runs
    edited = tmp_path / "edited"
    shutil.copytree(full, edited)
    config = (edited / "config.yaml").read_text()
    (edited / "config.yaml").write_text(config.replace("policy_hidden_sizes:\n  - 32\n  - 32", "policy_hidden_sizes:\n  - 16\n  - 16"))
    with pytest.raises(ConfigError, match="does not match this run's config"):
        host_loop.run(load_run_config(edited), edited, resume=True)


def test_nan_reward_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch, capsys):
    """NaN reward at iteration 7 (chunk 2): the run stops saying so and checkpoint 4 stays
    loadable; resuming it through the CLI hits the same NaN and exits 3 with the same line."""
    make_env = host_loop.make_env
    # 20 rollout steps per env per iteration (size=tiny): step 121 falls in iteration 7.
    inject = lambda env: NaNRewardWrapper(env, at=121)
    message = f"non-finite loss_total at iteration 7; last good checkpoint: {tmp_path / 'checkpoints' / '4'}"
    with pytest.raises(host_loop.NonFiniteError) as err:
        host_loop.run(compose_config(OVERRIDES), tmp_path, log=lambda line: None, env_wrapper=inject)
    assert str(err.value) == message
    assert checkpoint.manager(tmp_path).all_steps() == [4]
    policy, _, _, source = evaluate.load_run_policy(tmp_path)  # no final policy: the latest checkpoint
    assert source.endswith("checkpoints/4")
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(policy.params))

    monkeypatch.setattr(host_loop, "make_env", lambda *a, **k: inject(make_env(*a, **k)))
    assert cli.main([f"resume={tmp_path}"]) == 3
    assert capsys.readouterr().err == f"error: {message}\n"
    assert checkpoint.manager(tmp_path).all_steps() == [4]


class Scripts(HTMLParser):
    def __init__(self):
        super().__init__()
        self.scripts, self._type = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "script":
            self._type = dict(attrs).get("type", "")
            self.scripts.append((self._type, ""))

    def handle_data(self, data):
        if self._type is not None:
            kind, text = self.scripts[-1]
            self.scripts[-1] = (kind, text + data)

    def handle_endtag(self, tag):
        if tag == "script":
            self._type = None


def test_evaluate_and_render(runs, tmp_path, capsys):
    """Evaluate the cartpole run; render refuses it (no brax system to draw), so its policy is
    rendered on brax's inverted_pendulum (same observation and action) from an edited copy."""
    full, *_ = runs
    assert evaluate.main([str(full), "episodes=3", "checkpoint=12"]) == 0
    out = capsys.readouterr().out
    assert "checkpoints/12: 3 deterministic episodes, return " in out and " ± " in out
    assert evaluate.main([str(full), "episodes=3", "checkpoint=5"]) == 2
    assert "no checkpoint 5" in capsys.readouterr().err
    assert render.main([str(full)]) == 2
    assert "render draws a brax system; env 'cartpole' is pure JAX" in capsys.readouterr().err
    brax_run = tmp_path / "brax_run"
    shutil.copytree(full, brax_run)
    config = (brax_run / "config.yaml").read_text()
    (brax_run / "config.yaml").write_text(config.replace("name: cartpole\n  backend: jax", "name: inverted_pendulum\n  backend: generalized"))
    page = tmp_path / "policy.html"
    assert render.main([str(brax_run), f"out={page}"]) == 0
    parser = Scripts()
    parser.feed(page.read_text())
    importmap = json.loads(next(text for kind, text in parser.scripts if kind == "importmap"))
    assert importmap["imports"]["viewer"].endswith("/brax/visualizer/js/viewer.js")
    module = next(text for kind, text in parser.scripts if kind == "module")
    assert "import {Viewer} from 'viewer'" in module
    blob = next(text for kind, text in parser.scripts if "var system" in text).split('"')[1]
    system = json.loads(zlib.decompress(base64.b64decode(blob)))
    assert {"geoms", "states", "link_names"} <= set(system)
    assert len(system["states"]["x"]) >= 2


def test_guard_names_the_first_nonfinite_quantity():
    from lfnd_jax import guard

    metrics = {"loss_total": jnp.ones(()), "loss_value": jnp.ones(()), "train_episode_return": jnp.asarray(jnp.nan)}
    good, nan = {"w": jnp.ones(3)}, {"w": jnp.array([1.0, jnp.inf, 0.0])}
    code = jax.jit(guard.first_nonfinite)
    assert int(code(metrics, good, good, good)) == 0  # NaN outside the checked quantities is fine
    assert guard.describe(code(metrics, nan, nan, good), metrics) == "gradients (optimiser state)"
    assert guard.describe(code(metrics, good, good, nan), metrics) == "normalizer"
    bad_loss = dict(metrics, loss_value=jnp.asarray(jnp.nan))
    assert guard.describe(code(bad_loss, good, nan, good), bad_loss) == "loss_value"
    assert guard.quantities(metrics)[:2] == ("loss_total", "loss_value")


def test_write_atomic_leaves_the_old_file_whole_when_a_write_fails(tmp_path, monkeypatch):
    """A crash between writing and renaming keeps the previous result and leaves no temporary."""
    from lfnd_jax.files import write_atomic

    path = write_atomic(tmp_path / "sub" / "result.json", '{"done": 1}')
    assert path.read_text() == '{"done": 1}'
    write_atomic(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"

    def crash(self, target):
        raise OSError("disk gone")

    monkeypatch.setattr(Path, "replace", crash)
    with pytest.raises(OSError, match="disk gone"):
        write_atomic(path, "partial")
    assert path.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in path.parent.iterdir()) == ["result.json"]


def test_save_figure_writes_a_whole_png_or_keeps_the_old_one(tmp_path):
    """A figure goes through `write_atomic`: a PNG in its place, and a figure that fails to
    render leaves the previous file and no temporary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfnd_jax.files import save_figure

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    path = save_figure(fig, tmp_path / "curve.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = path.read_bytes()
    ax.set_title("$\\unknowncommand$")  # mathtext cannot parse it: savefig raises
    with pytest.raises(ValueError):
        save_figure(fig, path)
    plt.close(fig)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["curve.png"]
