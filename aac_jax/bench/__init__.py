"""Benchmarking tools: compiled-program timing and traces (:mod:`~aac_jax.bench.timing`), the update's
roofline counts (:mod:`~aac_jax.bench.roofline`) and kernel launches counted from compiled HLO
(:mod:`~aac_jax.bench.hlo_count`), for ``experiments/bench*.py``. Nothing in the trainer imports them."""
