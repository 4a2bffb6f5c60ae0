"""Where roloma finds its YAML configuration and its caches."""
from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

import yaml

_REPO_ROOT = Path(__file__).resolve().parents[1]


def repo_root() -> Path:
    """The checkout this package was installed from (editable install)."""
    return _REPO_ROOT


def config_dir() -> Path:
    """`$ROLOMA_CONFIG_DIR`, else the checkout's `config/`, else the installed `share/roloma/config`."""
    return _checkout_or_installed("config", os.environ.get("ROLOMA_CONFIG_DIR"))


def models_dir() -> Path:
    """Model files (the props' MJCF in `props/`): `$ROLOMA_MODELS_DIR`, else the checkout's `models/`,
    else the installed `share/roloma/models`."""
    return _checkout_or_installed("models", os.environ.get("ROLOMA_MODELS_DIR"))


def _checkout_or_installed(name: str, override: str | None) -> Path:
    """`override` if set, else the checkout's `<name>/` if there is one, else `<prefix>/share/roloma/<name>`
    of the install prefix that holds roloma (see `install_prefix`)."""
    if override:
        return Path(override)
    local = _REPO_ROOT / name
    return local if local.is_dir() else install_prefix() / "share" / "roloma" / name


def install_prefix() -> Path:
    """The prefix roloma is installed in: a colcon install's `install/roloma` (the first entry of
    `$AMENT_PREFIX_PATH` whose ament index lists roloma), else this interpreter's prefix (pip)."""
    marker = Path("share") / "ament_index" / "resource_index" / "packages" / "roloma"
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry and (Path(entry) / marker).is_file():
            return Path(entry)
    return Path(sys.prefix)


def cache_dir() -> Path:
    """Generated meshes and compiled kernels: `$ROLOMA_CACHE_DIR`, else `$XDG_CACHE_HOME/roloma`
    (default `~/.cache/roloma`). Entries are keyed by content hashes (source files, CasADi version,
    compiler flags), so checkouts on one machine share them safely and a change rebuilds only itself."""
    env = os.environ.get("ROLOMA_CACHE_DIR")
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    path = Path(env) if env else Path(xdg) / "roloma"
    path.mkdir(parents=True, exist_ok=True)
    return path


@lru_cache(maxsize=None)
def _load(path: str) -> dict:
    with open(path) as f:
        return yaml.safe_load(f) or {}


def config_path(name: str) -> Path:
    """The file of config `name`: `config/<name>.yaml`, or `name` itself when it is a path."""
    p = Path(name)
    return config_dir() / f"{name}.yaml" if not p.suffix else p


def load_config(name: str) -> dict:
    """Load `config/<name>.yaml` (or a path) as a dict. Raises FileNotFoundError with the path tried."""
    p = config_path(name)
    if not p.is_file():
        raise FileNotFoundError(f"roloma config not found: {p}")
    return _load(str(p.resolve()))
