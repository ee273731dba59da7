"""Evaluation-time perturbations a trained policy never saw: a weak actuator, a constant input
disturbance, and sensor noise, around any env of the package.

``Perturbed(env, Perturbation(...))`` follows the env protocol (``reset``, ``eval_reset``,
``step``, ``auto_reset`` and every other attribute pass through), so evaluation, ``aac-jax eval``
and the gain search run on it unchanged.  Per step, the policy's command ``a`` (in [-1, 1])
becomes ``actuator_gain * a + input_disturbance`` before the env clips and applies it: a motor
that delivers a fraction of what it is asked, and a constant force, torque or thrust offset
on the input (the classic constant input disturbance).  ``observation_noise`` adds Gaussian
noise of that standard deviation to ``obs.observation``, the state sensors the policy reads;
the goal measurement, the adviser and every metric stay on the true achieved goal.

Model mismatches that are physical constants (mass, inertia, hover voltage) are env config
fields instead, set with ``--env-set`` (``aac-jax eval --env-set mass=0.65``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import jax
import jax.numpy as jnp

from aac_jax.errors import BadInput

from .base import State

NOISE_SALT = 0x5E115
"""Folded into the noise keys, so the noise is not correlated with the env's own sampling."""


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """What is changed at evaluation time; the defaults change nothing."""

    actuator_gain: float = 1.0
    """Fraction of every command the actuators deliver (0.8: 20 % weaker)."""
    input_disturbance: float = 0.0
    """Constant added to every command (action units, before clipping to [-1, 1])."""
    observation_noise: float = 0.0
    """Standard deviation of Gaussian noise on ``obs.observation`` (the state sensors)."""
    noise_seed: int = 0
    """Seed of the sensor noise."""

    def __post_init__(self):
        for name in ("actuator_gain", "input_disturbance", "observation_noise"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise BadInput(f"perturbation {name} must be a finite number, got {value!r}")
        if self.actuator_gain < 0:
            raise BadInput(f"perturbation actuator_gain must be >= 0, got {self.actuator_gain}")
        if self.observation_noise < 0:
            raise BadInput(f"perturbation observation_noise must be >= 0, got {self.observation_noise}")

    @property
    def is_identity(self) -> bool:
        """True when nothing is perturbed."""
        return (self.actuator_gain, self.input_disturbance, self.observation_noise) == (1.0, 0.0, 0.0)

    @property
    def label(self) -> str:
        """How tables name the perturbation."""
        parts = []
        if self.actuator_gain != 1.0:
            parts.append(f"actuator gain x{self.actuator_gain:g}")
        if self.input_disturbance:
            parts.append(f"input disturbance {self.input_disturbance:+g}")
        if self.observation_noise:
            parts.append(f"sensor noise {self.observation_noise:g}")
        return ", ".join(parts) or "none"


def parse(settings) -> Perturbation:
    """A Perturbation from ``NAME=VALUE`` texts (``--perturb``), with a one-line error on bad input."""
    fields = {f.name: f.type for f in dataclasses.fields(Perturbation)}
    values = {}
    for text in settings:
        name, sep, value = str(text).partition("=")
        name = name.strip()
        if not sep or name not in fields:
            raise BadInput(f"--perturb takes NAME=VALUE with NAME one of {', '.join(fields)}, got {text!r}")
        try:
            values[name] = int(value) if name == "noise_seed" else float(value)
        except ValueError:
            raise BadInput(f"--perturb {name} needs a number, got {value!r}") from None
    return Perturbation(**values)


class Perturbed:
    """An env with a :class:`Perturbation` applied; see the module docstring."""

    def __init__(self, env, perturbation: Perturbation):
        self.env, self.perturbation = env, perturbation
        self.noise_key = jax.random.fold_in(jax.random.PRNGKey(perturbation.noise_seed), NOISE_SALT)

    def __getattr__(self, name):
        return getattr(self.env, name)

    def _sensed(self, state: State) -> State:
        sigma = self.perturbation.observation_noise
        if not sigma:
            return state
        # one key per (episode, step): the episode is told apart by its goal, which no step changes
        goal_bits = jax.lax.bitcast_convert_type(state.obs.desired_goal.astype(jnp.float32), jnp.uint32)
        key = jax.random.fold_in(self.noise_key, state.steps)
        key = jax.random.fold_in(key, jnp.sum(goal_bits * jnp.arange(1, goal_bits.size + 1, dtype=jnp.uint32)))
        observation = state.obs.observation
        noisy = observation + sigma * jax.random.normal(key, observation.shape, observation.dtype)
        return state.replace(obs=state.obs._replace(observation=noisy))

    def reset(self, key, adviser=None) -> State:
        return self._sensed(self.env.reset(key, adviser))

    def eval_reset(self, index, adviser=None) -> State:
        return self._sensed(self.env.eval_reset(index, adviser))

    def step(self, state: State, action, adviser=None) -> State:
        p = self.perturbation
        applied = p.actuator_gain * jnp.asarray(action, jnp.float32) + p.input_disturbance
        return self._sensed(self.env.step(state, applied, adviser))

    def auto_reset(self, state: State, key, adviser=None) -> State:
        fresh = self.reset(key, adviser)
        return jax.tree.map(lambda new, old: jnp.where(state.done, new, old), fresh, state)


def perturbed(env, perturbation: Optional[Perturbation]):
    """``env`` itself when nothing is perturbed, else the Perturbed env."""
    if perturbation is None or perturbation.is_identity:
        return env
    return Perturbed(env, perturbation)
