"""C code generation + compilation of casadi Functions, cached on disk.

`compile_function(fn)` writes C code for `fn`, compiles it with the system C compiler (`$CC`, default
`gcc`) into `cache_dir()/codegen/<name>_<hash>.so` and returns `casadi.external(...)`. The hash covers
`fn.serialize()`, the casadi version, the compiler and its flags, so a changed model or kernel gets a new
library and an existing one is only loaded. Concurrent compilations of the same kernel (several processes)
are serialised by a lock file and the library is published atomically (temp file + `os.replace`).

`ROLOMA_NO_CODEGEN=1` disables compilation (the original Function is returned). If compilation fails a
warning is issued and the original Function is returned.

Note: the returned external Function evaluates numerically (DM / numpy and MX calls); it cannot be called
with SX arguments, and its derivatives are only available if they were part of `fn`.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from roloma_planner.config import cache_dir

__all__ = ["compile_function", "codegen_dir", "compile_stats"]

#: counters for tests and diagnostics: compiled (gcc runs), loaded (cache hits), failed
compile_stats = {"compiled": 0, "loaded": 0, "failed": 0}


def codegen_dir() -> Path:
    """`cache_dir()/codegen`, created if needed."""
    d = cache_dir() / "codegen"
    d.mkdir(parents=True, exist_ok=True)
    return d


def _disabled() -> bool:
    return os.environ.get("ROLOMA_NO_CODEGEN", "").strip().lower() not in ("", "0", "false", "no")


def _key(fn: ca.Function, cc: str, flags: list[str]) -> str:
    h = hashlib.sha256()
    h.update(fn.serialize().encode())
    h.update(f"|casadi={ca.__version__}|cc={cc}|flags={' '.join(flags)}".encode())
    return h.hexdigest()[:20]


class _FileLock:
    """Exclusive advisory lock on `path` (fcntl; no-op where unavailable)."""

    def __init__(self, path: Path):
        self.path = path
        self.fd = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover - non-POSIX
            return self
        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            import fcntl
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
        return False


def compile_function(fn: ca.Function, name: str | None = None, opt: str = "-O1",
                     with_jacobian: bool = False) -> ca.Function:
    """Code-generate, compile (cached) and load `fn`; returns a `casadi.external` Function.

    name: C name of the kernel and prefix of the library file (default `fn.name()`).
    opt: optimisation flag for the compiler ("-O1" is the best compile-time/speed trade-off for
    large SX kernels; -O2/-O3 compile much longer for little gain).
    with_jacobian: also compile `fn.jacobian()` into the library (as `jac_<name>`), so the loaded
    external is differentiable (casadi derives forward/reverse products from it).
    """
    if _disabled():
        return fn
    name = name or fn.name()
    if not name.isidentifier():
        raise ValueError(f"kernel name {name!r} must be a valid C identifier")
    if name != fn.name():
        # rename: re-create the Function under the new name (SX functions are re-expanded, cheap)
        fn = ca.Function(name, fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in(),
                         fn.call(fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()),
                         fn.name_in(), fn.name_out())
    cc = os.environ.get("CC", "gcc")
    flags = [opt, "-fPIC", "-shared"]
    key = _key(fn, cc, flags + (["+jac"] if with_jacobian else []))
    out_dir = codegen_dir()
    so_path = out_dir / f"{name}_{key}.so"
    if so_path.is_file():
        return _load(name, so_path)
    with _FileLock(out_dir / f".{name}_{key}.lock"):
        if so_path.is_file():                        # another process finished while we waited
            return _load(name, so_path)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}_", dir=out_dir))
        try:
            c_file = f"{name}_{key}.c"
            cg = ca.CodeGenerator(c_file, {"with_header": False})
            cg.add(fn)
            if with_jacobian:
                cg.add(fn.jacobian())
            cg.generate(str(tmp) + os.sep)
            tmp_so = tmp / f"{name}.so"
            cmd = [cc, *flags, "-o", str(tmp_so), str(tmp / c_file), "-lm"]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
            os.replace(tmp_so, so_path)
            compile_stats["compiled"] += 1
        except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
            compile_stats["failed"] += 1
            warnings.warn(f"codegen of '{name}' failed, using the interpreted Function: {exc}",
                          RuntimeWarning, stacklevel=2)
            return fn
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return ca.external(name, str(so_path))


def _load(name: str, so_path: Path) -> ca.Function:
    compile_stats["loaded"] += 1
    return ca.external(name, str(so_path))
