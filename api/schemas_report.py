"""The request of the command line's grasp report (``graspq analyze FILE``): the grasp
fields of ``POST /v1/quality`` plus, optionally, external wrenches whose optimal contact
forces the report adds. Not an HTTP route; it validates like one."""

from __future__ import annotations

from pydantic import Field, model_validator

from graspq.errors import InvalidInput

from .schemas import GraspRequest, Objective, Vec


class ReportRequest(GraspRequest):
    external_wrenches: list[Vec] | None = Field(None, min_length=1, description=(
        "External wrenches to balance, SI ([force; torque], torque about `center`): the report "
        "then has the optimal contact forces for each."))
    objective: Objective = Field("min_normal_sum", description=(
        "min_normal_sum, min_max_normal, max_margin (needs max_normal_force) or min_norm."))
    max_normal_force: float | None = Field(None, gt=0, description="Bound on every normal force, N.")

    @model_validator(mode="after")
    def _bound(self):
        if self.objective == "max_margin" and self.max_normal_force is None:
            raise InvalidInput("max_normal_force", "required", "required with objective max_margin")
        return self
