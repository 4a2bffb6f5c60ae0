"""Command-line argument parsing shared by every `roloma` subcommand (no heavy imports).

Bad input raises `UsageError`; `roloma_planner.cli.main.main` prints it as one line and exits with code 2.
"""
from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path


class UsageError(ValueError):
    """Bad command-line input: one line, exit code 2."""


def description(doc: str | None) -> str:
    """A command's --help description: the first paragraph of its module docstring, on one line."""
    para = (doc or "").strip().split("\n\n")[0]
    return " ".join(para.split())


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, but an argument error is one line on stderr (`PROG: error: ... (see PROG --help)`) and
    exit code 2, without the usage lines; its subcommands' parsers are of the same class."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _finite_float(text: str, zero_ok: bool) -> float:
    """A finite number > 0 (>= 0 with zero_ok), else argparse's type error."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(v) and (v > 0 or (zero_ok and v == 0))):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number {'>=' if zero_ok else '>'} 0")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _finite_float(text, False)


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _finite_float(text, True)


def output_file(text: str) -> str:
    """argparse type: a file to be written. Its folder is created; an error if that fails or the file cannot be
    written there (checked by opening it for appending; a file that did not exist is removed again)."""
    p = Path(text).expanduser()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        existed = p.exists()
        with open(p, "ab"):
            pass
        if not existed:
            p.unlink()
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write {text}: {e.strerror or e}") from None
    return text


def output_dir(text: str) -> str:
    """argparse type: a folder to be written into; created, and an error if that fails or it is not writable."""
    p = Path(text).expanduser()
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write into the folder {text}: {e.strerror or e}") from None
    return text


def new_dir(text: str) -> str:
    """argparse type: a folder that a writer creates (a rosbag2 recording): its parent must be writable."""
    p = Path(text).expanduser()
    output_dir(str(p.parent))
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a folder")
    return text


def _whole_number(text: str, least: int) -> int:
    """A whole number >= least, else argparse's type error."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if v < least:
        raise argparse.ArgumentTypeError(f"{text} must be >= {least}")
    return v


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    return _whole_number(text, 1)


def nonnegative_int(text: str) -> int:
    """argparse type: a whole number >= 0."""
    return _whole_number(text, 0)


def parse_floats(text: str, what: str, count: int | tuple[int, ...] | None = None) -> list[float]:
    """'1,2,3' -> [1.0, 2.0, 3.0], finite, with `count` entries (or one of `count`)."""
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise UsageError(f"{what} needs comma-separated numbers, got '{text}'") from None
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{what} needs finite numbers, got '{text}'")
    counts = (count,) if isinstance(count, int) else count
    if counts is not None and len(vals) not in counts:
        raise UsageError(f"{what} needs {' or '.join(str(c) for c in counts)} numbers, got {len(vals)}")
    return vals


def parse_pose(text: str | None):
    """'x,y,z[,qx,qy,qz,qw]' -> Pose (world frame), or None."""
    if text is None:
        return None
    from roloma_planner.requests import Pose

    vals = parse_floats(text, "--target", (3, 7))
    return Pose(vals[:3], vals[3:] if len(vals) == 7 else [0.0, 0.0, 0.0, 1.0])


def parse_json_object(text: str | None, what: str = "--params") -> dict:
    """A JSON object from the command line ({} for None or empty)."""
    if not text:
        return {}
    try:
        v = json.loads(text)
    except json.JSONDecodeError as e:
        raise UsageError(f"{what} is not valid JSON: {e}") from None
    if not isinstance(v, dict):
        raise UsageError(f"{what} must be a JSON object, e.g. '{{\"radius\": 0.2}}'")
    return v
