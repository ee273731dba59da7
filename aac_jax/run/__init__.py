"""Host plumbing of a run: the one chunk driver, run outputs and checkpoints, result tables,
re-evaluation, and the batch sweeps (``run.sweep``)."""
