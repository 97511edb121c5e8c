"""Progress of long runs: stage records on the logger ``surfwbn.progress``, and the iteration bar.

The library never prints. Each set-up step that can take seconds (reading, normals, area
elements, quadrature, feature lines, trees, analysis, reconstruction) runs inside
:func:`stage`, which logs an INFO record on :data:`LOGGER` when the step starts and one
with its elapsed time when it ends. Nothing shows unless a handler takes them:
:func:`stage_lines` attaches one that writes them as lines on stderr (the command line
and ``surfwbn.sample(..., progress=True)`` use it), and an application may attach its own,
e.g. ``logging.basicConfig(level=logging.INFO)``. Each record carries ``stage`` (the step's
name), ``seconds`` (None at the start) and ``depth`` (how many stages it runs inside).
"""

from __future__ import annotations

import contextvars
import logging
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["LOGGER", "stage", "stage_lines", "IterationBar"]

#: The logger of the stage records; silent unless a handler is attached.
LOGGER = logging.getLogger("surfwbn.progress")

# stages open around the current one, for the indentation of nested stage lines
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("surfwbn_progress_depth", default=0)


@contextmanager
def stage(name: str) -> Iterator[None]:
    """Report the step run inside the ``with`` block as a stage called ``name``.

    Logs ``"<name> ..."`` at the start and ``"<name> done in <s> s"`` at a normal end (none
    after an error, whose message says enough); costs nothing when no handler listens.
    """
    if not LOGGER.isEnabledFor(logging.INFO):
        yield
        return
    depth = _DEPTH.get()
    LOGGER.info("%s ...", name, extra={"stage": name, "seconds": None, "depth": depth})
    token = _DEPTH.set(depth + 1)
    start = time.perf_counter()
    try:
        yield
    finally:
        _DEPTH.reset(token)
    seconds = time.perf_counter() - start
    LOGGER.info("%s done in %.1f s", name, seconds, extra={"stage": name, "seconds": seconds, "depth": depth})


#: Seconds a stage runs before its start line shows; a quicker stage gets its end line only.
START_DELAY = 0.5

#: Off a terminal, seconds from the start of a command during which its end lines are held
#: back (and dropped if it fails): a quick failure's stderr is its one-line error.
HOLD = 2.0


class _StageLines(logging.Handler):
    # each stage record as one line on stderr, indented by its depth: the start of a stage
    # shows once it has run ``delay`` seconds or a stage inside it starts (never when
    # ``delay`` is None), so that a quick stage is one line; tqdm.write keeps a bar whole.
    # ``held`` collects the lines until ``write_held`` writes them (at the end of the hold, by
    # a timer, or at the next line after it) and lines are written as they come from then on
    def __init__(self, prefix: str, delay: float | None, held: list[str] | None = None) -> None:
        super().__init__(logging.INFO)
        self.prefix, self.delay, self.held = prefix, delay, held
        self.pending: tuple[logging.LogRecord, threading.Timer] | None = None
        self.guard = threading.Lock()
        self.hold_until = float("inf")

    def write(self, record: logging.LogRecord) -> None:
        indent = "  " * getattr(record, "depth", 0)
        line = f"{self.prefix}: {indent}{record.getMessage()}"
        if self.held is not None and time.perf_counter() < self.hold_until:
            self.held.append(line)
            return
        self.write_held()
        _write_line(line)

    def write_held(self) -> None:
        # the held lines written, and the lines from now on as they come
        held, self.held = self.held or [], None
        for line in held:
            _write_line(line)

    def release_held(self) -> None:
        with self.guard:
            if self.held is not None:
                self.write_held()

    def show_pending(self) -> None:
        with self.guard:
            self.flush_pending()

    def flush_pending(self, *, show: bool = True) -> logging.LogRecord | None:
        # the start record waiting for its delay, written (unless not ``show``) and cleared
        if self.pending is None:
            return None
        record, timer = self.pending
        self.pending = None
        timer.cancel()
        if show:
            self.write(record)
        return record

    def emit(self, record: logging.LogRecord) -> None:
        with self.guard:
            if getattr(record, "stage", None) is None or self.delay == 0:
                self.flush_pending()
                self.write(record)
            elif record.seconds is None and self.delay is None:
                pass  # end lines only
            elif record.seconds is None:  # a start: shown later, or never if the stage ends first
                self.flush_pending()
                timer = threading.Timer(self.delay, self.show_pending)
                timer.daemon = True
                self.pending = (record, timer)
                timer.start()
            else:
                waiting = self.pending is not None and self.pending[0].stage == record.stage
                self.flush_pending(show=not waiting)
                self.write(record)


def _write_line(line: str) -> None:
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)
    sys.stderr.flush()


@contextmanager
def stage_lines(
    prefix: str = "surfwbn",
    *,
    enabled: bool = True,
    live: bool | None = None,
    delay: float = START_DELAY,
    hold: float | None = None,
) -> Iterator[None]:
    """Write the stage records of the ``with`` block as lines ``<prefix>: <stage> ...`` on stderr.

    ``live`` (by default: when stderr is a terminal): each stage's start line shows once it
    has run ``delay`` seconds (0: at once), its end line ``<stage> done in <s> s`` when it
    ends. Not live (a log, a pipe): the end lines only, each written (and flushed) when its
    stage ends, so that a log follows the run; but those of the first ``hold`` seconds
    (:data:`HOLD` unless given) are held back until then and dropped if the block fails
    within them, so that a failed
    run's stderr is, as far as it can be, its one-line error. Does nothing when ``enabled``
    is False (quiet runs). The logger's level is restored on exit, so a library user's own
    logging set-up is left as it was.
    """
    if not enabled:
        yield
        return
    if live is None:
        live = bool(getattr(sys.stderr, "isatty", lambda: False)())
    handler = _StageLines(prefix, delay if live else None, None if live else [])
    timer = None
    if not live:
        hold = HOLD if hold is None else hold
        handler.hold_until = time.perf_counter() + hold
        timer = threading.Timer(hold, handler.release_held)
        timer.daemon = True
        timer.start()
    level = LOGGER.level
    LOGGER.addHandler(handler)
    LOGGER.setLevel(logging.INFO)
    failed = True
    try:
        yield
        failed = False
    finally:
        LOGGER.removeHandler(handler)
        LOGGER.setLevel(level)
        if timer is not None:
            timer.cancel()
        with handler.guard:
            handler.flush_pending(show=False)  # a stage cut short by an error: no late line
            if failed:
                handler.held = None  # the lines still held back stay unwritten
            else:
                handler.write_held()


class IterationBar:
    """A tqdm bar on stderr over a run's iterations, fed by the sampler's callback.

    Silent when ``quiet``; the bar appears at the first iteration (after the set-up's stage
    lines) with the energy and the marginal error, and closes at the end of the ``with``
    block. Pass :meth:`update` as the sampler's ``callback``.

    Parameters
    ----------
    total : int
        The iteration cap (the bar's length; a converged run ends short of it).
    quiet : bool
        No bar at all.
    desc : str
        The bar's label.
    """

    def __init__(self, total: int, *, quiet: bool, desc: str = "sampling") -> None:
        self.total, self.quiet, self.desc = total, quiet, desc
        self.bar = None

    def update(self, state) -> None:
        """Advance the bar by one iteration of the :class:`~surfwbn.sampler.SamplerState` ``state``."""
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, desc=self.desc, unit="it", file=sys.stderr)
        self.bar.update(1)
        self.bar.set_postfix(energy=f"{state.energy_history[-1]:.5f}", marginal=f"{state.marginal_error:.1e}")

    def __enter__(self) -> IterationBar:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()
