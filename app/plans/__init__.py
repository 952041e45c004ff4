"""Planning as a service: plan once, keep the exact arrays for preview and dispatch."""

from app.plans.service import PlanService, decimated_samples

__all__ = ["PlanService", "decimated_samples"]
