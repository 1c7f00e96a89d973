"""Dependency reasoning for the NAMO planner (paper Eq. 10): failure context, reasoners, validation, cache."""
