"""`python -m experiments.slim_wheels dir=.whl`.

Rewrites, in place, the wheels carried to the device (`../shared/tools/gpu-wheels.sh` fetches
them into `.whl`) without the parts that training never imports: mujoco's `experimental/` (its
Studio viewer's web assets and native UI modules: 15.8 of mujoco 3.17.0's 26.7 MB) and
mujoco-mjx's `test_data/` (6.5 of its 7.3 MB). The device tool carries 64 MiB with the tree, and
demonstration sets made elsewhere travel in that room (humanoid's are 3.5-7.6 MB each). Each
wheel's `RECORD` loses the dropped files' lines, so pip installs it as before; a wheel with
nothing to drop is left as it is, so a second run changes nothing.
"""

from __future__ import annotations

import os
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from experiments.options import parse_own_options, run_cli
from lfnd_jax import config as config_lib

DROPPED = {"mujoco": ("mujoco/experimental/",), "mujoco_mjx": ("mujoco/mjx/test_data/",)}  # distribution -> member prefixes


@dataclass
class SlimConfig:
    dir: Optional[str] = None  # the folder of wheels, e.g. .whl


def slim_wheel(wheel: Path, prefixes: tuple[str, ...]) -> int:
    """Rewrite `wheel` without its members under `prefixes` (and their `RECORD` lines); the
    number of files dropped (0: the wheel is left untouched)."""
    with zipfile.ZipFile(wheel) as source:
        members = source.infolist()
        kept = [m for m in members if not m.filename.startswith(prefixes)]
        if len(kept) == len(members):
            return 0
        partial = wheel.with_name(wheel.name + ".partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as target:
            for member in kept:
                data = source.read(member)
                if member.filename.endswith(".dist-info/RECORD"):
                    lines = data.decode().splitlines(keepends=True)
                    data = "".join(line for line in lines if not line.startswith(prefixes)).encode()
                target.writestr(member, data, compress_type=zipfile.ZIP_DEFLATED)
    os.replace(partial, wheel)
    return len(members) - len(kept)


def slim_wheels(folder: Path, log=print) -> None:
    """`slim_wheel` on each wheel of `folder` that `DROPPED` names, one line each; a folder
    lacking one of those distributions is refused before any wheel is rewritten."""
    wheels = {dist: sorted(folder.glob(f"{dist}-*.whl")) for dist in DROPPED}
    for dist, found in wheels.items():
        if not found:
            raise config_lib.ConfigError(f"dir: {folder} holds no {dist}-*.whl (fetch the wheels with ../shared/tools/gpu-wheels.sh)")
    for dist, found in wheels.items():
        for wheel in found:
            before = wheel.stat().st_size / 1e6
            dropped = slim_wheel(wheel, DROPPED[dist])
            log(f"{wheel.name}: {before:.1f} MB -> {wheel.stat().st_size / 1e6:.1f} MB ({dropped} files under {', '.join(DROPPED[dist])} dropped)"
                if dropped else f"{wheel.name}: {before:.1f} MB, nothing to drop")


def main(argv: Optional[list] = None) -> int:
    def body() -> None:
        cfg = parse_own_options(list(sys.argv[1:] if argv is None else argv), SlimConfig(), "experiments.slim_wheels")
        if not cfg.dir or not Path(cfg.dir).is_dir():
            raise config_lib.ConfigError(f"dir=FOLDER of wheels is required{f' ({cfg.dir} is not a folder)' if cfg.dir else ''}, e.g. dir=.whl")
        slim_wheels(Path(cfg.dir))

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
