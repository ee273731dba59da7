"""The adviser primitives, below both the envs and the core: one module per adviser kind (``pid``,
``adaptive``, ``antiwindup``, ``attitude``, ``pose``: each its spec, its adviser and its registry
record), the registry (``kinds``), and ``gains`` / ``adviser``, which gather the specs and the
advisers with the functions that read any of them.  The envs carry an adviser's memory in
their state and the trainer builds advisers from specs, so both import this layer and neither
imports the other's way back."""
