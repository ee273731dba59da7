"""The pure, jitted core: the config, the extended observation, replay and HER, the training
program (for any registered agent, :mod:`aac_jax.agents`) and the one evaluation rollout; the
advisers live below it in :mod:`aac_jax.advising`.  Nothing here touches files or the process."""
