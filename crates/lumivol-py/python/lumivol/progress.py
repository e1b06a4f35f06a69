"""Progress of long work (illumination passes, the Monte Carlo reference, frames), as the CLI
shows it with a bar on a terminal.

Every call that runs engine work takes ``progress=``:

- ``None`` (the default): a bar on ``sys.stderr`` when it is a terminal, nothing otherwise
  (scripts, batch jobs and Dask workers stay quiet);
- ``True``: always a bar (``tqdm``'s, which draws a widget in Jupyter, when ``tqdm`` is
  installed; otherwise a text bar on ``sys.stderr``); ``False``: nothing;
- a callable ``progress(label, done, total)``: called from the calling thread (with the GIL)
  whenever the work moved, at most every 50 ms, with the stage's label (``"lao"``, ``"glp"``,
  ``"DAO histograms"``, ``"render"``…), the units done and the stage's units (a pass's
  directions, a frame's tiles). Raising from it cancels the work and the exception propagates.

Ctrl-C cancels the work either way (``KeyboardInterrupt``).
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Optional

Callback = Callable[[str, int, int], Any]


class TextBar:
    """A one-line bar on a stream: ``      lao [=========>          ] 12/32``."""

    WIDTH = 30

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.label: Optional[str] = None
        self.drawn = False

    def __call__(self, label: str, done: int, total: int) -> None:
        if label != self.label and self.drawn:
            self.stream.write("\n")
        self.label = label
        filled = self.WIDTH * done // total if total else self.WIDTH
        bar = "=" * max(filled - 1, 0) + (">" if 0 < filled < self.WIDTH else "=" if filled else "")
        self.stream.write(f"\r{label:>16} [{bar:<{self.WIDTH}}] {done}/{total}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False


class TqdmBar:
    """The same on ``tqdm`` (``tqdm.auto``: a widget in Jupyter), a bar per stage."""

    def __init__(self, tqdm):
        self.tqdm = tqdm
        self.bar = None
        self.label: Optional[str] = None

    def __call__(self, label: str, done: int, total: int) -> None:
        if self.bar is None or label != self.label:
            self.close()
            self.bar = self.tqdm(total=total, desc=label, leave=False)
            self.label = label
        if self.bar.total != total:
            self.bar.total = total
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _bar():
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return TextBar()
    return TqdmBar(tqdm)


@contextmanager
def resolve(progress: Any) -> Iterator[Optional[Callback]]:
    """The callable the native calls take for ``progress=`` (see the module's text), closed
    (its bar ended) when the work is over."""
    if progress is None:
        isatty = getattr(sys.stderr, "isatty", None)
        progress = bool(isatty and isatty())
    if progress is False:
        yield None
        return
    if progress is True:
        bar = _bar()
        try:
            yield bar
        finally:
            bar.close()
        return
    if not callable(progress):
        raise ValueError(f"progress: expected None, True, False or a callable, got {progress!r}")
    yield progress
