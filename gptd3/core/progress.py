"""Progress bars for long work: a widget in a notebook, text in a terminal, and, when a stage runs under
the pipeline's stage runner (:mod:`gptd3.run`), a report to the runner's terminal.

papermill captures everything a kernel prints into the executed notebook, so a bar drawn inside a
headless stage would never reach the person running ``make reproduce``. The runner therefore sets
:data:`CHANNEL_ENV` to a file; every bar appends its state to it as JSON lines (at most once a second)
and the runner draws them in its own terminal (:func:`follow`).
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

from tqdm import tqdm as text_tqdm
from tqdm.auto import tqdm

CHANNEL_ENV = "GPTD3_PROGRESS_FILE"
"""Environment variable naming the file the stage runner reads progress from."""


class Progress:
    """A tqdm bar (``tqdm.auto``: a widget in Jupyter) that also reports to the stage runner.

    Args:
        total: Units of work.
        desc: What is being done, e.g. ``TD3_1 seeds``.
        unit: Name of one unit.
    """

    def __init__(self, total: int, desc: str, unit: str = "step") -> None:
        self.desc, self.unit, self.total = desc, unit, total
        self.n = 0
        self.postfix = ""
        self._t0 = time.monotonic()
        self._sent = 0.0
        self._channel = os.environ.get(CHANNEL_ENV)
        self.bar = tqdm(total=total, desc=desc, unit=unit, mininterval=2.0, smoothing=0.05, dynamic_ncols=True)

    def update(self, n: int) -> None:
        self.n += n
        self.bar.update(n)
        self._report()

    def note(self, text: str) -> None:
        """A short status beside the bar, e.g. ``3/6 jobs done``."""
        self.postfix = text
        self.bar.set_postfix_str(text, refresh=False)
        self._report(force=True)

    def close(self) -> None:
        self._report(force=True, done=True)
        self.bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _report(self, force: bool = False, done: bool = False) -> None:
        now = time.monotonic()
        if not self._channel or (not force and now - self._sent < 1.0):
            return
        self._sent = now
        event = {
            "desc": self.desc,
            "unit": self.unit,
            "n": self.n,
            "total": self.total,
            "note": self.postfix,
            "elapsed": round(now - self._t0, 1),
            "done": done,
        }
        with open(self._channel, "a") as f:
            f.write(json.dumps(event) + "\n")


def follow(path: Path, stop: threading.Event, stream) -> None:
    """Draw the bars reported to ``path`` on ``stream`` (the runner's terminal) until ``stop`` is set."""
    bars: dict[str, text_tqdm] = {}
    pos = 0
    while True:
        finished = stop.is_set()
        if path.is_file():
            with open(path) as f:
                f.seek(pos)
                chunk = f.read()
                pos = f.tell()
            for line in chunk.splitlines():
                e = json.loads(line)
                bar = bars.get(e["desc"])
                if bar is None:
                    bar = bars[e["desc"]] = text_tqdm(
                        total=e["total"],
                        desc=f"  {e['desc']}",
                        unit=e["unit"],
                        file=stream,
                        mininterval=1.0,
                        smoothing=0.1,
                        leave=True,
                    )
                bar.update(e["n"] - bar.n)
                if e["note"]:
                    bar.set_postfix_str(e["note"], refresh=False)
                if e["done"]:
                    bar.close()
        if finished:
            break
        stop.wait(1.0)
    for bar in bars.values():
        bar.close()
