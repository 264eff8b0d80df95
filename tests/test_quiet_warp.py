"""mujoco-mjx's optional Warp notice stays off stdout; everything else that module prints stays."""

import subprocess
import sys

import pytest

from lfnd_jax import quiet_warp


class _PrintingLoader:
    """Stands in for the real loader: prints the notice and another line, then maybe fails."""

    def __init__(self, fail: bool):
        self.fail = fail

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        print("Failed to import warp: No module named 'warp'")
        print("something else")
        print("Failed to import mujoco_warp: No module named 'warp'")
        if self.fail:
            raise ImportError("broken")


def test_importing_brax_through_lfnd_jax_prints_no_warp_notice():
    out = subprocess.run(
        [sys.executable, "-c", "import inspect, lfnd_jax.envs, mujoco.mjx.warp as w; print('loaded', 'WARP_INSTALLED' in inspect.getsource(w))"],
        capture_output=True, text=True, check=True,
    ).stdout
    assert out == "loaded True\n"


@pytest.mark.parametrize("fail", [False, True])
def test_only_the_two_notices_are_dropped_even_when_the_import_fails(fail, capsys):
    loader = quiet_warp._QuietLoader(_PrintingLoader(fail))
    if fail:
        with pytest.raises(ImportError, match="broken"):
            loader.exec_module(None)
    else:
        loader.exec_module(None)
    assert capsys.readouterr().out == "something else\n"
