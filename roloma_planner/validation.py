"""Validation at the boundary: every input is checked before it reaches a solver, with a reason that
names the field and says what is wrong. No ROS here; the planner node, the command line and a notebook
user get the same answers.

- `check_params(defaults, given, nullable)`: task parameters, typed by the task's YAML defaults (the
  one source of defaults): numbers finite (int or float), booleans, strings, lists of the default's
  length and element type, nested objects with the default's keys. `null` only where `nullable` says.
- `check_solver_options(options)`: an allow-list of IPOPT options with types and ranges.
- `load_trajectory_checked(path)`: a trajectory file (keys, shapes, finiteness, positive intervals,
  meta an object, size) or ValueError with the reason.
- `LIMITS`: the sizes the planner accepts (intervals per problem, duration, request strings).
"""
from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np

LIMITS = {
    "max_intervals": 1000,          # duration x rate of one problem (the default tasks: 100-250)
    "max_duration_s": 60.0,         # [s] of one planned motion
    "min_rate_hz": 5.0,
    "max_rate_hz": 1000.0,
    "max_params_json_bytes": 65536,  # a request's params_json
    "max_name_chars": 128,          # task, objective, frame names
    "max_path_chars": 4096,         # a file path
    "max_string_param_chars": 256,  # a string task parameter
    "max_list_param_len": 64,       # a list task parameter whose length is free (e.g. the crawl gait)
    "max_trajectory_file_bytes": 256 * 2 ** 20,
}


class ValidationError(ValueError):
    """A bad input; the message names the field."""


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_value(path: str, default, value, nullable: set[str]):
    """`value` checked against the type of `default`; returns it (numbers as float/int)."""
    if value is None:
        if default is None or path in nullable:
            return None
        raise ValidationError(f"{path}: null where {_kind(default)} is expected")
    if default is None:                      # optional: a number or a 3-vector
        if _is_number(value):
            return _finite(path, value)
        if isinstance(value, list) and len(value) == 3 and all(_is_number(v) for v in value):
            return [_finite(f"{path}[{i}]", v) for i, v in enumerate(value)]
        raise ValidationError(f"{path}: expected null, a number or a list of 3 numbers, got {_show(value)}")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValidationError(f"{path}: expected true or false, got {_show(value)}")
        return value
    if _is_number(default):
        if not _is_number(value):
            raise ValidationError(f"{path}: expected a number, got {_show(value)}")
        v = _finite(path, value)
        if isinstance(default, int) and not float(v).is_integer():
            raise ValidationError(f"{path}: expected a whole number, got {value}")
        return int(v) if isinstance(default, int) else float(v)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ValidationError(f"{path}: expected a string, got {_show(value)}")
        if len(value) > LIMITS["max_string_param_chars"]:
            raise ValidationError(f"{path}: string of {len(value)} characters (at most "
                                  f"{LIMITS['max_string_param_chars']})")
        return value
    if isinstance(default, list):
        if not isinstance(value, list):
            raise ValidationError(f"{path}: expected a list like {_show(default)}, got {_show(value)}")
        fixed = all(_is_number(d) for d in default)
        if fixed and len(value) != len(default):
            raise ValidationError(f"{path}: expected {len(default)} numbers, got {len(value)}")
        if not 0 < len(value) <= LIMITS["max_list_param_len"]:
            raise ValidationError(f"{path}: list of {len(value)} entries (1..{LIMITS['max_list_param_len']})")
        proto = default[0] if default else None
        return [_check_value(f"{path}[{i}]", proto, v, nullable) for i, v in enumerate(value)]
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ValidationError(f"{path}: expected an object with keys {sorted(default)}, got {_show(value)}")
        unknown = sorted(set(value) - set(default))
        if unknown:
            raise ValidationError(f"{path}: unknown key(s) {unknown} (known: {sorted(default)})")
        return {k: _check_value(f"{path}.{k}", d, value.get(k, d), nullable) for k, d in default.items()}
    raise ValidationError(f"{path}: no schema for this parameter")


def _finite(path: str, v) -> float:
    if not math.isfinite(float(v)):
        raise ValidationError(f"{path}: {v} is not a finite number")
    return v


def _kind(default) -> str:
    if isinstance(default, bool):
        return "true or false"
    if _is_number(default):
        return "a number"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, list):
        return "a list"
    return "an object"


def _show(v) -> str:
    s = json.dumps(v, default=str, allow_nan=True)
    return s if len(s) <= 60 else s[:57] + "..."


def check_params(defaults: dict, given: dict | None, nullable: tuple[str, ...] = (), prefix: str = "params_json") -> dict:
    """The defaults overridden by `given`, every value checked against its default's type. Unknown keys,
    wrong types, null, NaN / Infinity are refused with the field's name."""
    given = dict(given or {})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ValidationError(f"unknown parameter(s) {unknown} (known: {', '.join(sorted(defaults))})")
    nul = {f"{prefix}.{n}" for n in nullable}
    out = dict(defaults)
    for k, v in given.items():
        out[k] = _check_value(f"{prefix}.{k}", defaults[k], v, nul)
    return out


# IPOPT options a request may set: name -> (type, low, high) or (str, allowed values)
SOLVER_OPTIONS = {
    "max_iter": (int, 1, 10000),
    "tol": (float, 1e-12, 1.0),
    "acceptable_tol": (float, 1e-12, 1e3),
    "acceptable_iter": (int, 0, 1000),
    "constr_viol_tol": (float, 1e-12, 1.0),
    "dual_inf_tol": (float, 1e-12, 1e6),
    "mu_init": (float, 1e-12, 1e3),
    "mu_strategy": (str, ("monotone", "adaptive")),
    "max_wall_time": (float, 0.1, 3600.0),
    "max_cpu_time": (float, 0.1, 3600.0),
    "print_level": (int, 0, 12),
    "hessian_approximation": (str, ("exact", "limited-memory")),
    "bound_push": (float, 1e-12, 1.0),
    "bound_frac": (float, 1e-12, 0.5),
}


def check_solver_options(options) -> dict:
    """A request's solver options, each on the allow-list with its type and range."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValidationError(f"params_json.solver_options: expected an object, got {_show(options)}")
    out = {}
    for k, v in options.items():
        path = f"params_json.solver_options.{k}"
        spec = SOLVER_OPTIONS.get(k)
        if spec is None:
            raise ValidationError(f"{path}: not an allowed solver option (allowed: {', '.join(sorted(SOLVER_OPTIONS))})")
        kind = spec[0]
        if kind is str:
            if v not in spec[1]:
                raise ValidationError(f"{path}: {_show(v)} is not one of {list(spec[1])}")
            out[k] = v
            continue
        if not _is_number(v) or not math.isfinite(float(v)):
            raise ValidationError(f"{path}: expected a finite number, got {_show(v)}")
        if kind is int and not float(v).is_integer():
            raise ValidationError(f"{path}: expected a whole number, got {v}")
        lo, hi = spec[1], spec[2]
        if not lo <= v <= hi:
            raise ValidationError(f"{path}: {v} outside {lo}..{hi}")
        out[k] = int(v) if kind is int else float(v)
    return out


def check_problem_size(duration: float, rate_hz: float, prefix: str = "params_json") -> None:
    """Duration and rate in range, and the number of intervals within LIMITS."""
    if not (_is_number(duration) and math.isfinite(duration) and 0 < duration <= LIMITS["max_duration_s"]):
        raise ValidationError(f"{prefix}.duration: {duration} s outside (0, {LIMITS['max_duration_s']:g}] s")
    check_rate_hz(rate_hz, f"{prefix}.rate_hz")
    n = int(round(duration * rate_hz))
    if n > LIMITS["max_intervals"]:
        raise ValidationError(f"duration x rate_hz: {duration:g} s x {rate_hz:g} Hz = {n} intervals, more than the "
                              f"{LIMITS['max_intervals']} one problem may have")
    if n < 2:
        raise ValidationError(f"duration x rate_hz: {duration:g} s x {rate_hz:g} Hz = {n} interval(s); at least 2")


def check_rate_hz(rate_hz: float, name: str = "params_json.rate_hz") -> None:
    """A transcription rate [Hz] within LIMITS; `name` says where it came from in the error."""
    if not (_is_number(rate_hz) and LIMITS["min_rate_hz"] <= rate_hz <= LIMITS["max_rate_hz"]):
        raise ValidationError(f"{name}: {rate_hz} outside {LIMITS['min_rate_hz']:g}..{LIMITS['max_rate_hz']:g} Hz")


def check_string(name: str, value: str, limit_key: str = "max_name_chars") -> None:
    limit = LIMITS[limit_key]
    if len(value) > limit:
        raise ValidationError(f"{name}: {len(value)} characters (at most {limit})")


def load_trajectory_checked(path: str | os.PathLike, robot=None):
    """`Trajectory.load` with every way a file can be wrong turned into ValueError with the reason: not a
    file, too large, empty, not a zip (.npz), a missing key, wrong shapes, non-finite values, intervals of
    zero or negative length, meta not a JSON object; with `robot`, also joints and feet not the robot's."""
    from roloma_planner.trajectory import Trajectory

    p = Path(path)
    if not p.is_file():
        raise ValidationError(f"trajectory_path: {path} is not a file")
    size = p.stat().st_size
    if size == 0:
        raise ValidationError(f"trajectory_path: {path} is empty")
    if size > LIMITS["max_trajectory_file_bytes"]:
        raise ValidationError(f"trajectory_path: {path} has {size} bytes (at most {LIMITS['max_trajectory_file_bytes']})")
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as e:
        raise ValidationError(f"trajectory_path: {path} is not a readable .npz ({type(e).__name__}: {e})") from None
    missing = sorted({"t", "q", "v", "tau", "lam", "stance"} - set(arrays))
    if missing:
        raise ValidationError(f"trajectory_path: {path} is not a roloma trajectory (missing {missing})")
    meta = {}
    if "meta" in arrays:
        try:
            meta = json.loads(str(arrays["meta"]))
        except (json.JSONDecodeError, ValueError) as e:
            raise ValidationError(f"trajectory_path: meta is not JSON ({e})") from None
        if not isinstance(meta, dict):
            raise ValidationError(f"trajectory_path: meta must be a JSON object, not {type(meta).__name__}")
    for k in ("t", "q", "v", "tau", "lam"):
        a = arrays[k]
        if a.dtype.kind not in "fiu":
            raise ValidationError(f"trajectory_path: '{k}' is not numeric ({a.dtype})")
        if not np.all(np.isfinite(a)):
            raise ValidationError(f"trajectory_path: '{k}' has NaN or infinite values")
    t = arrays["t"]
    if t.ndim != 1 or t.size < 2:
        raise ValidationError(f"trajectory_path: 't' must be a vector of at least 2 times, has shape {t.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValidationError("trajectory_path: 't' must increase strictly (an interval of zero or negative length)")
    if t.size - 1 > LIMITS["max_intervals"]:
        raise ValidationError(f"trajectory_path: {t.size - 1} intervals (at most {LIMITS['max_intervals']})")
    if robot is not None:
        for k, n in (("q", robot.nq), ("v", robot.nv), ("tau", robot.nj)):
            if arrays[k].ndim != 2 or arrays[k].shape[1] != n:
                raise ValidationError(f"trajectory_path: '{k}' has shape {arrays[k].shape}: this robot needs {n} columns")
    try:
        traj = Trajectory(t, arrays["q"], arrays["v"], arrays["tau"], arrays["lam"], arrays["stance"], meta)
        if robot is not None:
            traj.check_robot(robot)
    except ValueError as e:
        raise ValidationError(f"trajectory_path: {e}") from None
    qn = np.linalg.norm(traj.q[:, 3:7], axis=1)
    if np.any(np.abs(qn - 1.0) > 1e-3):
        raise ValidationError("trajectory_path: base quaternions are not unit length")
    return traj
