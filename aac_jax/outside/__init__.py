"""Policies from elsewhere, with an adviser in front: the authors' pretrained actors, Stable-Baselines3
models, plain Python functions and this package's own runs, evaluated and tuned on Gymnasium envs
(``aac-jax eval-policy`` and ``tune-policy``). A product around the method: nothing in the trainer
imports it."""
