"""Where the package's shared files (msg_configs/, config/, bags/, layouts/, launch/) live: source tree or install prefix."""
from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

PACKAGE = "shell_manipulator_sim"
_MARKER = "msg_configs"


@lru_cache(maxsize=1)
def share_dir() -> Path:
    """The directory holding msg_configs/ and config/.

    Order: $SHELL_MANIPULATOR_SIM_SHARE; the source checkout (editable install, tests); the ament index
    (colcon install); <sys.prefix>/share/<pkg> (plain pip install).
    """
    candidates: list[Path] = []
    if env := os.environ.get("SHELL_MANIPULATOR_SIM_SHARE"):
        candidates.append(Path(env))
    candidates.append(Path(__file__).resolve().parent.parent)
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # not installed through ament, or AMENT_PREFIX_PATH unset
        pass
    candidates.append(Path(sys.prefix) / "share" / PACKAGE)
    for candidate in candidates:
        if (candidate / _MARKER).is_dir():
            return candidate
    raise FileNotFoundError(f"cannot find the {PACKAGE} share directory (looked in {', '.join(map(str, candidates))})")


def msg_configs_dir() -> Path:
    return share_dir() / "msg_configs"


def config_dir() -> Path:
    return share_dir() / "config"


def bags_dir() -> Path:
    return share_dir() / "bags"


def layouts_dir() -> Path:
    """The Foxglove layouts (live/view_layout.py writes them)."""
    return share_dir() / "layouts"


def launch_dir() -> Path:
    return share_dir() / "launch"


def shared_data_dir() -> Path:
    """The project's read-only measured data (../shared/data relative to the project root)."""
    if env := os.environ.get("SHELL_MANIPULATOR_SIM_DATA"):
        return Path(env)
    return share_dir().parent / "shared" / "data"
