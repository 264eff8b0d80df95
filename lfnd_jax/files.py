"""Result files written whole or not at all: a crash mid-write leaves the old file or none.

Sweeps and runs skip work whose result file is there and complete, so a half-written file
would be read back as a result; writing beside it and renaming (atomic on one filesystem)
makes that impossible. Reports and figures go the same way, so that a killed report leaves the
previous one readable. The temporary name carries the process id, so processes writing the
same file at once (e.g. stored programs) do not share one.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, Union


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


def save_figure(fig: Any, path: Union[str, Path], dpi: int = 100) -> Path:
    """`write_atomic` of a matplotlib figure, in the format of `path`'s suffix (e.g. png)."""
    data = io.BytesIO()
    fig.savefig(data, format=Path(path).suffix.lstrip("."), dpi=dpi)
    return write_atomic(path, data.getvalue())
