"""Output to a pipe whose reader may leave early (`vcable_validate BAG | head`)."""

import os
import sys


def write_to_pipe(write, out=None):
    """Run `write()` and flush `out` (stdout); False, quietly, if the reader left first.

    Python would report the broken pipe again when it flushes at exit, so the stream is
    pointed at /dev/null: no traceback, and the exit code stays the caller's to choose.
    """
    out = out or sys.stdout
    try:
        write()
        out.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), out.fileno())
        return False
    return True
