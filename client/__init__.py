"""A typed Python client for the GraspQ REST API v1 (sync and async, on httpx).

It depends on none of GraspQ's other packages, so it installs and imports wherever
httpx does.
"""

from .rest import AsyncGraspQClient, GraspQClient, GraspQError

__all__ = ["AsyncGraspQClient", "GraspQClient", "GraspQError"]
