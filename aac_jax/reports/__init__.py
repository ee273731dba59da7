"""Statistics and figures of results: bootstrap and Wilson intervals with the verdict rule
(:mod:`~aac_jax.reports.stats`), the training curves (:mod:`~aac_jax.reports.plotting`) and
TensorBoard's event files (:mod:`~aac_jax.reports.tfevents`), which the run folders, the sweep
reports and the experiments' pages share."""
