"""A typed Python client for the GraspQ REST API v1 (sync and async, on httpx).

It depends on none of GraspQ's other packages, so it installs and imports wherever
httpx does. A 4xx/5xx answer raises :class:`APIError`.
"""

import warnings

from .rest import APIError, AsyncGraspQClient, GraspQClient

__all__ = ["APIError", "AsyncGraspQClient", "GraspQClient"]


def __getattr__(name: str):
    if name == "GraspQError":  # the old name, which clashed with graspq.errors.GraspQError
        warnings.warn("graspq.client.GraspQError is deprecated; use graspq.client.APIError",
                      DeprecationWarning, stacklevel=2)
        return APIError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
