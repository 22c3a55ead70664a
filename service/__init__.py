"""GraspQ's web layer: the FastAPI app, its routers, middlewares, problem+json errors, the mesh store and settings, on top of :mod:`graspq.api`."""
