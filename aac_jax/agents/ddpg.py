"""DDPG with target networks (Lillicrap et al. 2016), as an agent of its own: one critic, no
target policy smoothing, the actor and the targets updated with every critic update.

It is TD3's learner with those three settings fixed (so its update is TD3's, tested there
against a NumPy known answer); ``exploration_noise`` is its one setting.
"""

from __future__ import annotations

import dataclasses

from aac_jax.agents import td3


@dataclasses.dataclass(frozen=True)
class Settings:
    """DDPG's own static settings (``--agent-set NAME=VALUE``)."""

    exploration_noise: float = 0.1
    """Standard deviation of the Gaussian noise added to the behaviour action (actions lie in [-1, 1]); >= 0."""

    def as_td3(self) -> td3.Settings:
        return td3.Settings(
            exploration_noise=self.exploration_noise, target_noise=0.0, policy_delay=1, twin_critics=False
        )

    def problems(self) -> list[str]:
        return self.as_td3().problems()


@dataclasses.dataclass(frozen=True)
class DDPG(td3.TD3):
    """TD3's learner with one critic, no smoothing and no delay."""

    name: str = "ddpg"
    Settings = Settings

    @classmethod
    def build(cls, settings: Settings, spec, action_size: int) -> "DDPG":
        agent = td3.TD3.build(settings.as_td3(), spec, action_size)
        return cls(agent.networks, agent.action_size, agent.critic_loss, agent.settings)
