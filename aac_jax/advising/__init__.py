"""The adviser primitives, below both the envs and the core: adviser specs (``gains``: parsing,
labels, the kind registry) and the advisers themselves (``adviser``: the PID, adaptive,
anti-windup, attitude and pose advisers and ``build``).  The envs carry an adviser's memory in
their state and the trainer builds advisers from specs, so both import this layer and neither
imports the other's way back."""
