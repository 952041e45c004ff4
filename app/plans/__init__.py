"""Planning as a service: plan once, keep the exact arrays for preview and dispatch."""

from app.plans.service import PlanService, decimated_samples
from app.plans.workers import PlanWorkers

__all__ = ["PlanService", "PlanWorkers", "decimated_samples"]
