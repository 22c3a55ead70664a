"""GraspQ's public request and response schemas and the operations behind them.

Transport-free: the HTTP service (:mod:`graspq.service`), the batch runner
(:mod:`graspq.batch`) and the command line all validate input through these schemas and
call these operations, so each gets the same answer for the same request.
"""
