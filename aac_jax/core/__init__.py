"""The pure, jitted core: the PID adviser, the config, replay and HER, SAC, the training
program and the one evaluation rollout.  Nothing here touches files or the process."""
