"""Run a CLI's `main` in a fresh interpreter and report whether jax got imported: the tests that
a typo is caught before jax's and brax's imports (seconds) share it."""

import subprocess
import sys
from pathlib import Path
from typing import Optional


def run_main(module: str, argv: list, cwd: Path, env: Optional[dict] = None) -> tuple[list, str]:
    """`module.main(argv)` in a new process: (stdout words: [exit code, 'jax' in sys.modules], stderr)."""
    code = f"import sys; from {module} import main; code = main({argv!r}); print(code, 'jax' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=cwd, timeout=120)
    return out.stdout.split(), out.stderr
