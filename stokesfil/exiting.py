"""Leaving a process at once: stdout and stderr flushed, then ``os._exit``.

Once numba's compiled code is loaded, the interpreter's teardown of every module costs about
0.3 s per process (reports/startup.md). The command (:func:`stokesfil.cli.leave`, after the
exit functions) and the sweep's pool workers (after multiprocessing has flushed their result
queues) skip it: by then they have closed their files and stores, waited for their children
and shut their pools down, so the teardown would only cost time.
"""

from __future__ import annotations

import os
import sys
from typing import NoReturn


def exit_now(code: int) -> NoReturn:
    """Flush stdout and stderr (a reader that went away or a closed stream is passed over)
    and end the process with ``code``, without the interpreter's teardown."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)
