"""Locates the project's asset folder (source checkout or installed wheel) and its commit."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def assets_dir() -> Path:
    """The `assets/` folder: the repository's top level (editable install) or the wheel's copy.

    The wheel maps the top-level `assets/` to `when2ask_manip/assets/` (see pyproject.toml), so
    one package holds code and data wherever it is installed.
    """
    for candidate in (_PACKAGE_DIR / "assets", _PACKAGE_DIR.parent / "assets"):
        if (candidate / "kitchen.xml").is_file():
            return candidate
    raise FileNotFoundError(
        f"when2ask-manip assets not found next to {_PACKAGE_DIR}; reinstall the package "
        "(pip install -e . from the repository, or the built wheel)"
    )


def asset_path(*parts: str) -> Path:
    """A file under the asset folder; raises FileNotFoundError naming it when missing."""
    path = assets_dir().joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"asset {'/'.join(parts)!r} not found under {assets_dir()}")
    return path


def git_sha() -> str:
    """The commit of the code that is running (recorded in checkpoints), or "unknown"."""
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=_PACKAGE_DIR, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
