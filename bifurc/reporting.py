"""How a run reports: progress lines on stderr, numerical failures as one-line RunFailed.

What the commands print (bifurc.cli): result tables on stdout, flushed row by row where a
row is one computed point (branch, demo); every other progress line (steady paths, eigen
solves, periods of a time integration) one line on stderr.  A numerical failure raises
RunFailed with one line: what failed, where, and which file holds what was computed.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager

import numpy as np

from .params import RunFailed, RunInterrupted

NUMERICAL_FAILURES = (RuntimeError, ArithmeticError, np.linalg.LinAlgError, MemoryError)


def first_line(err):
    """The first line of an exception's message (its type's name if it has none)."""
    text = str(err).strip()
    return text.splitlines()[0].strip() if text else type(err).__name__


def note(message):
    """A progress line on stderr, at once (also when stderr is a file or a pipe)."""
    print(message, file=sys.stderr, flush=True)


@contextmanager
def failure_names(what, saved=lambda: "nothing was saved"):
    """Numerical failures inside become RunFailed("{what}: {error}; {saved()}") and Ctrl-C
    RunInterrupted("{saved()}"); `what` and `saved` may be callables (asked at the failure:
    where the run got to, what the files hold by then)."""
    try:
        yield
    except (RunFailed, RunInterrupted):
        raise
    except KeyboardInterrupt:
        raise RunInterrupted(saved()) from None
    except NUMERICAL_FAILURES as err:
        where = what() if callable(what) else what
        raise RunFailed(f"{where}: {type(err).__name__}: {first_line(err)}; {saved()}") from err
