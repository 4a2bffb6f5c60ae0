"""A progress line on stderr for long commands: a bar redrawn in place on a terminal, one line per phase
(and every 10 s) otherwise, so logs stay readable. No dependency beyond the standard library."""
from __future__ import annotations

import sys
import time


class Progress:
    """`update(phase, fraction=None, detail="")`; `close()` ends the line. fraction in [0, 1] or None."""

    def __init__(self, label: str, stream=None, width: int = 24):
        self.label, self.stream, self.width = label, stream or sys.stderr, width
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self.phase, self.last_line, self.open, self.unshown, self.last_text = None, 0.0, False, "", ""

    def update(self, phase: str, fraction: float | None = None, detail: str = "") -> None:
        now = time.monotonic()
        bar = ""
        if fraction is not None:
            n = int(round(max(0.0, min(1.0, fraction)) * self.width))
            bar = f" [{'#' * n}{'.' * (self.width - n)}] {100 * fraction:3.0f} %"
        text = f"[{self.label}] {phase}{bar} {detail} ({now - self.t0:.0f} s)".rstrip()
        self.last_text = text
        if self.tty:
            self.stream.write("\r\033[K" + text)
            self.open = True
        elif phase != self.phase or now - self.last_line >= 10.0:
            self.stream.write(text + "\n")
            self.last_line, self.unshown = now, ""
        else:
            self.unshown = text                      # shown at close() if nothing follows
        self.stream.flush()
        self.phase = phase

    def log(self, message: str, out=None) -> None:
        """A line of its own (to `out`, default the bar's stream) without breaking the bar: on a terminal the bar
        is cleared, the line printed and the bar redrawn below it."""
        out = out or self.stream
        if self.tty and self.open:
            self.stream.write("\r\033[K")
            self.stream.flush()
        out.write(message + "\n")
        out.flush()
        if self.tty and self.open and self.phase is not None:
            self.stream.write(self.last_text)
            self.stream.flush()

    def close(self) -> None:
        if self.unshown:
            self.stream.write(self.unshown + "\n")
            self.unshown = ""
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False


def solve_progress(bar: Progress):
    """A solver progress sink `(iteration, objective, constraint violation, elapsed s)` that draws `bar`. A solve
    that restarts its count (NLP 3 after its NLP 1 warm start) is shown as the next solve."""
    state = {"solve": 1, "last": -1}

    def sink(it: int, f: float, viol: float, elapsed: float) -> None:
        if it < state["last"]:
            state["solve"] += 1
        state["last"] = it
        bar.update(f"solve {state['solve']}", None, f"iteration {it}, objective {f:.5g}, violation {viol:.1e}")

    return sink
