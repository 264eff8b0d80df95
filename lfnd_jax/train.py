"""The CLI: `python -m lfnd_jax.train env=walker2d [method=lfnd] [size=gpu] ...`.

Bad overrides are caught here, before jax, brax or MJX are imported (a typo costs a second,
not the several seconds those imports take); the training itself is `lfnd_jax.host_loop.run`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Optional

from lfnd_jax import config as config_lib


def _error(err: Exception, code: int) -> int:
    """Report `err` as one line on stderr; returns the exit code."""
    print(f"error: {err}", file=sys.stderr)
    return code


def _exit_code(job: Callable[[], object]) -> int:
    """Run `job`; 0 if it finishes, 2 on bad input (one line on stderr), 3 on non-finite training."""
    from lfnd_jax import host_loop
    from lfnd_jax.demos import DemoError

    try:
        job()
    except (config_lib.ConfigError, DemoError) as err:
        return _error(err, 2)
    except host_loop.NonFiniteError as err:
        return _error(err, 3)
    return 0


def main(argv: Optional[list] = None) -> int:
    """CLI entry point: Hydra composes `conf/config.yaml` with the overrides in `argv`.

    `resume=RUN_DIR` (alone) continues a run from its latest checkpoint with the config in
    RUN_DIR/config.yaml. Exit codes: 2 bad input (one line on stderr), 3 non-finite training.
    """
    import hydra
    from hydra.core.hydra_config import HydraConfig

    args = list(sys.argv[1:] if argv is None else argv)
    resume = [a for a in args if a.startswith("resume=")]
    try:
        if resume:
            others = [a for a in args if a not in resume]
            if len(resume) > 1 or others:
                raise config_lib.ConfigError(
                    "resume=RUN_DIR takes the run's config from RUN_DIR/config.yaml and no other arguments; "
                    f"drop: {' '.join(resume[1:] + others)}"
                )
            run_dir = Path(resume[0].split("=", 1)[1])
            cfg = config_lib.load_run_config(run_dir)
        elif all(a in ("-m", "--multirun") for a in args if a.startswith("-")):  # other flags: Hydra's own
            config_lib.check_overrides([a for a in args if not a.startswith("-")])
    except config_lib.ConfigError as err:
        return _error(err, 2)
    from lfnd_jax import compile_cache, host_loop

    compile_cache.use_default()
    if resume:
        return _exit_code(lambda: host_loop.run(cfg, run_dir, resume=True, stored_programs=True))

    config_lib.register_configs()
    exit_code = {"value": 0}

    @hydra.main(config_path=str(config_lib.CONF_DIR), config_name="config", version_base="1.3")
    def _main(cfg) -> None:
        run_dir = Path(cfg.run_dir) if cfg.run_dir else Path(HydraConfig.get().runtime.output_dir)
        exit_code["value"] = _exit_code(lambda: host_loop.run(cfg, run_dir, stored_programs=True))

    sys.argv = [sys.argv[0]] + args
    _main()
    return exit_code["value"]


if __name__ == "__main__":
    sys.exit(main())
