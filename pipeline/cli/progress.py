"""A progress line on a terminal (stderr) for work that lasts more than a few seconds."""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress line on a terminal (stderr) for work that lasts more than a few seconds."""

    def __init__(self, label: str, delay_s: float = 2.0, stream=None):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.active = self.stream.isatty()
        self.t0 = time.perf_counter()
        self.delay = delay_s
        self.shown = False

    def __call__(self, done: float, total: float, unit: str = "s"):
        if not self.active:
            return
        el = time.perf_counter() - self.t0
        if el < self.delay:
            return
        frac = done / total if total else 1.0
        eta = el * (1 - frac) / frac if frac > 0 else float("nan")
        self.stream.write(
            f"\r{self.label}: {done:.4g}/{total:.4g} {unit} ({100 * frac:5.1f} %), "
            f"elapsed {el:6.1f} s, left ~{eta:6.1f} s "
        )
        self.stream.flush()
        self.shown = True

    def close(self):
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
