"""Adviser design on trained weights: stability (error-model identification, Routh-Hurwitz,
the gain search), the figures and the renderer, all on the core's rollout."""
