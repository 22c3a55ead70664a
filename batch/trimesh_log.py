"""trimesh's surface sampler reports a shortfall ("only got 139/200 samples!") as a
warning on its ``trimesh.sample`` logger. The shortfall is expected (rejection sampling
at a minimum spacing; the callers ask for enough points) and tells a user nothing, but
with no logging configured Python prints it on stderr, in the middle of a progress bar
or a command's output. :func:`drop_sampling_shortfall` filters exactly those records at
that logger; every other trimesh message, and all other logging, is left alone.
"""

from __future__ import annotations

import logging
import re

SOURCE = "trimesh.sample"
_SHORTFALL = re.compile(r"only got \d+/\d+ samples!?$")


class SamplingShortfall(logging.Filter):
    """Drops trimesh's "only got N/M samples" records.

    >>> f = SamplingShortfall()
    >>> rec = lambda msg: logging.LogRecord(SOURCE, logging.WARNING, "", 0, msg, None, None)
    >>> f.filter(rec("only got 139/200 samples!")), f.filter(rec("mesh is not watertight"))
    (False, True)
    """

    def filter(self, record: logging.LogRecord) -> bool:
        return not _SHORTFALL.match(record.getMessage())


def drop_sampling_shortfall() -> None:
    """Install the filter on trimesh's sampling logger (once per process)."""
    logger = logging.getLogger(SOURCE)
    if not any(isinstance(f, SamplingShortfall) for f in logger.filters):
        logger.addFilter(SamplingShortfall())
