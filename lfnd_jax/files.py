"""Result files written whole or not at all: a crash mid-write leaves the old file or none.

Sweeps and runs skip work whose result file is there and complete, so a half-written file
would be read back as a result; writing beside it and renaming (atomic on one filesystem)
makes that impossible. The temporary name carries the process id, so processes writing the
same file at once (e.g. stored programs) do not share one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Union


def write_atomic(path: Union[str, Path], data: Union[bytes, str]) -> Path:
    """Write `data` (text as UTF-8) to `path`, creating its folder, through a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
