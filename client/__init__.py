"""A typed Python client for the GraspQ REST API v1 (sync and async, on httpx).

It depends on none of GraspQ's other packages, so it installs and imports wherever
httpx does. A 4xx/5xx answer raises :class:`APIError`.
"""

from .rest import APIError, AsyncGraspQClient, GraspQClient

__all__ = ["APIError", "AsyncGraspQClient", "GraspQClient"]

