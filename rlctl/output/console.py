"""What a command tells its user: printed to stdout and kept in the job's log file.

Hydra gives every run a ``<command>.log`` through a ``logging.FileHandler`` on the root
logger; ``say`` prints a result and hands the same text to those file handlers only, so
the log holds what the user saw, with a time stamp, and the console gets it once.
"""

from __future__ import annotations

import logging

LOG = logging.getLogger("rlctl")


def say(text: str) -> None:
    """Print ``text``; append it to the run's log file(s) when Hydra set one up."""
    print(text, flush=True)
    record = LOG.makeRecord(LOG.name, logging.INFO, __file__, 0, text, None, None)
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler):
            handler.handle(record)
