"""Where this package's data files are: installed under share/pgde_bench, else in the source tree."""

from __future__ import annotations

from pathlib import Path

PACKAGE = 'pgde_bench'


def share_file(relative: str, source: Path) -> Path:
    """share/pgde_bench/``relative`` of the installed package, else ``source`` (the source tree's copy)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory(PACKAGE)) / relative
        if path.is_file():
            return path
    except (ImportError, LookupError, OSError):   # not installed, or no ament environment
        pass
    return source
