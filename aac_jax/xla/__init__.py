"""The machine under the core: the XLA:CPU set-up, the persistent compilation cache, device
sharding and kernel counts.  Imports nothing else of aac_jax."""
