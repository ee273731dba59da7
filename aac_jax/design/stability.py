"""Adviser design: Routh-Hurwitz on the paper's error model, identification of a trained
actor's error dynamics, and a vmapped search over PID gains.

The model (paper section 4, docs/method.md, the adviser), per goal dimension ``i``::

    e_i'' = a0_i e_i + a1_i e_i' + sum_j B_ij eps_j + d_i

``e = g_d - g_a`` is the goal error and ``eps`` the synthetic error the actor is shown in
place of ``g_a - g_d`` (so ``eps = -e`` without an adviser).  Under the PID adviser
``eps = -Kp e - Ki int(e) - Kd e'`` the closed loop of dimension ``i`` (decoupled, ``b = B_ii``)
has the characteristic polynomial

    s^3 + (b Kd - a1) s^2 + (b Kp - a0) s + b Ki,

which is the paper's ``s^3 + Kd' s^2 + Kp' s + Ki`` for ``b = 1``.  Routh-Hurwitz: stable iff
``b Kd - a1 > 0``, ``b Ki > 0`` and ``(b Kd - a1)(b Kp - a0) > b Ki``.  The appendix's MIMO
condition for command tracking is ``rho(I - B) < 1``.
"""

from aac_jax.design.gain_search import (  # noqa: F401  (this module gathers the three parts)
    GainMetrics,
    GainSearch,
    SearchResult,
    check_grid_size,
    gain_grid,
    make_gain_search,
    parse_range,
    search_gains,
)
from aac_jax.design.identify import (  # noqa: F401
    MODEL_FILE,
    PROBE,
    ErrorModel,
    ProbeSettings,
    fit_error_model,
    identify,
    identify_actors,
    judged_dims,
    load_model,
    probe_rollouts,
    save_model,
)
from aac_jax.design.routh_hurwitz import (  # noqa: F401
    CONDITIONS,
    MARGINAL,
    STABLE,
    UNKNOWN,
    UNSTABLE,
    RouthResult,
    characteristic,
    command_tracking,
    coupled_verdict,
    model_verdict,
    routh_hurwitz,
    stable_region,
    unstable_warnings,
)
