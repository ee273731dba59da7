"""Which MJX backend steps an env's MuJoCo model, and what the warp backend needs around it.

* ``"mjx"``: MJX's own JAX implementation, on any device (the default, and the only one on a CPU).
* ``"mjx-warp"``: MuJoCo Warp through MJX (``put_model(m, impl="warp")``), on a CUDA GPU with
  ``warp-lang`` installed (MJX's ``warp`` extra).  Asked for anywhere else it is refused, one line.

Warp keeps two buffers of fixed size that the JAX backend does not: the **contacts** of one call are
one pool shared by all its worlds (``naconmax``), and the **constraint rows** of each world
(``njmax``).  A step that needs more sets a bit of its world's ``overflow`` mask and goes on with the
excess dropped, printing a warning at most.  So here both are sized from the model, never guessed:

* :func:`contacts_per_world`: every geom pair MuJoCo's collision filter lets through (the rules of
  the MuJoCo documentation's "Collision detection" section: contype/conaffinity, bodies welded
  together, parent and child, ``<exclude>``; plus explicit ``<pair>`` elements), each at the most
  contacts its collision function makes (:data:`PAIR_CONTACTS`);
* :func:`constraints_per_world`: those contacts at the rows their ``condim`` takes in the model's
  friction cone, plus the equality constraints, joint limits and dof friction;

and the env carries each world's overflow mask (the bits of :data:`FATAL_OVERFLOW`), so that a run
whose buffers overflowed anyway stops with an error instead of going on with contacts dropped.
"""

from __future__ import annotations

import importlib.util
import itertools
from typing import NamedTuple

import mujoco
import numpy as np

from aac_jax.errors import BadInput

BACKENDS = ("mjx", "mjx-warp")
"""The values of an MJX env's ``physics`` setting."""

_G = mujoco.mjtGeom
PAIR_CONTACTS = {
    frozenset((_G.mjGEOM_PLANE, _G.mjGEOM_SPHERE)): 1,
    frozenset((_G.mjGEOM_PLANE, _G.mjGEOM_CAPSULE)): 2,
    frozenset((_G.mjGEOM_PLANE, _G.mjGEOM_ELLIPSOID)): 1,
    frozenset((_G.mjGEOM_PLANE, _G.mjGEOM_CYLINDER)): 4,
    frozenset((_G.mjGEOM_PLANE, _G.mjGEOM_BOX)): 4,
    frozenset((_G.mjGEOM_SPHERE,)): 1,
    frozenset((_G.mjGEOM_SPHERE, _G.mjGEOM_CAPSULE)): 1,
    frozenset((_G.mjGEOM_SPHERE, _G.mjGEOM_BOX)): 1,
    frozenset((_G.mjGEOM_CAPSULE,)): 2,
    frozenset((_G.mjGEOM_CAPSULE, _G.mjGEOM_BOX)): 2,
    frozenset((_G.mjGEOM_BOX,)): 8,
}
"""The most contacts MuJoCo's (and MuJoCo Warp's) collision function of a primitive pair makes:
a box on a plane touches with its 4 lowest corners, two boxes with up to 8 clipped points.  Any
other pair is counted at ``mujoco.mjMAXCONPAIR``, the most any collision function may return."""

_OVERFLOW_BITS = {  # MuJoCo Warp's OverflowType, spelled out so that the check needs no warp import
    "nefc (njmax)": 1 << 0,
    "njmax_nnz": 1 << 1,
    "broadphase (naconmax)": 1 << 2,
    "narrowphase (naconmax)": 1 << 3,
    "ccd": 1 << 4,
    "hfield": 1 << 5,
    "contact match": 1 << 6,
    "nvmax": 1 << 7,
    "epa horizon": 1 << 8,
    "tactile": 1 << 11,
    "bad qacc": 1 << 12,
}
FATAL_OVERFLOW = int(np.bitwise_or.reduce(list(_OVERFLOW_BITS.values())))
"""The overflow bits after which a step's physics is not MuJoCo's: a buffer ran out (or the
acceleration was not finite).  Left out: reaching the solver's or the line search's iteration cap,
which the JAX backend does silently too."""


def overflow_names(mask: int) -> list[str]:
    """The buffers an overflow mask names."""
    return [name for name, bit in _OVERFLOW_BITS.items() if int(mask) & bit]


def warp_missing() -> str | None:
    """Why the warp backend cannot run in this process (None when it can): no CUDA device for
    JAX, or no ``warp-lang``."""
    import jax

    if not any(d.platform == "gpu" for d in jax.devices()):
        return f"JAX has no CUDA device here (its devices: {', '.join(sorted({d.platform for d in jax.devices()}))})"
    if importlib.util.find_spec("warp") is None:
        return "warp-lang is not installed (pip install 'mujoco-mjx[warp]')"
    return None


def require(physics: str, env_name: str) -> None:
    """Refuse, in one line, the warp backend where this process cannot run it (the env's own
    ``config_choices`` refuse a name that is no backend)."""
    if physics == "mjx-warp":
        missing = warp_missing()
        if missing is not None:
            raise BadInput(
                f"{env_name}: physics=mjx-warp runs on a CUDA GPU with warp-lang, and {missing}; "
                "physics=mjx (the default) runs anywhere"
            )


class Placed(NamedTuple):
    """An MJX model on its backend, and (warp) the one-world data every step starts from."""

    model: object
    """The ``mjx.Model``."""
    warp_data: object
    """Warp only: an ``mjx.Data`` of one world with the buffers sized here, which a step fills from
    the state an env carries (None on the JAX backend, whose ``make_data`` needs no sizes)."""


def put_model(m: mujoco.MjModel, physics: str, worlds: int = 1) -> Placed:
    """``m`` on this process's first local device (mjx defaults to ``jax.devices()[0]``, another
    host's in a multi-host run) on backend ``physics``; on warp with its contact pool sized for
    ``worlds`` worlds (irrelevant to a model whose geoms never collide) and its printout of overflows
    silenced (an env carries the overflow bits and a run that raises one stops with its own error;
    warp would also print every line search that reaches its cap, which the JAX backend does
    silently).  Call it eagerly, outside any trace (``jax.ensure_compile_time_eval``)."""
    import jax

    from . import _mjx

    mjx, device = _mjx.load(), jax.local_devices()[0]
    if physics != "mjx-warp":
        return Placed(mjx.put_model(m, device=device), None)
    model = mjx.put_model(m, device=device, impl="warp")
    model = model.replace(opt=model.opt.replace(_impl=model.opt._impl.replace(warn_overflow=0)))
    pool = contacts_per_world(m) * int(worlds)
    data = mjx.make_data(m, device=device, impl="warp", naconmax=pool, njmax=constraints_per_world(m))
    return Placed(model, data)


def candidate_pairs(m: mujoco.MjModel) -> list[tuple[int, int]]:
    """The geom pairs ``(g1, g2)``, ``g1 < g2``, that MuJoCo's collision filter passes to its narrow
    phase: by contype/conaffinity, not within one weld body, not two dof-less weld bodies, not a
    body and its (non-world) parent unless that filter is disabled, not an ``<exclude>``d body pair;
    and every explicit ``<pair>``."""
    filter_parent = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    excluded = set(int(s) for s in m.exclude_signature[: m.nexclude])
    pairs = set()
    for g1, g2 in itertools.combinations(range(m.ngeom), 2):
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
        w1, w2 = int(m.body_weldid[b1]), int(m.body_weldid[b2])
        if not ((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1])):
            continue
        if w1 == w2 or (m.body_dofnum[w1] == 0 and m.body_dofnum[w2] == 0):
            continue
        p1, p2 = int(m.body_weldid[m.body_parentid[w1]]), int(m.body_weldid[m.body_parentid[w2]])
        if filter_parent and w1 != 0 and w2 != 0 and (w1 == p2 or w2 == p1):
            continue
        if (min(b1, b2) << 16) + max(b1, b2) in excluded:
            continue
        pairs.add((g1, g2))
    for i in range(m.npair):
        g1, g2 = sorted((int(m.pair_geom1[i]), int(m.pair_geom2[i])))
        pairs.add((g1, g2))
    return sorted(pairs)


def pair_contacts(m: mujoco.MjModel, g1: int, g2: int) -> int:
    """The most contacts the pair's collision function makes (:data:`PAIR_CONTACTS`)."""
    kinds = frozenset((int(m.geom_type[g1]), int(m.geom_type[g2])))
    return PAIR_CONTACTS.get(kinds, int(mujoco.mjMAXCONPAIR))


def contacts_per_world(m: mujoco.MjModel) -> int:
    """The most contacts one world of the model can have at once (at least 1)."""
    return max(1, sum(pair_contacts(m, g1, g2) for g1, g2 in candidate_pairs(m)))


def _rows_per_contact(m: mujoco.MjModel, condim: int) -> int:
    """Constraint rows of one contact: 1 frictionless; else 2 (condim - 1) in a pyramidal cone,
    condim in an elliptic one."""
    if condim == 1:
        return 1
    return condim if m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else 2 * (condim - 1)


def _pair_condim(m: mujoco.MjModel, g1: int, g2: int) -> int:
    """The condim of a contact between two geoms: the higher priority's, else the larger."""
    p1, p2 = int(m.geom_priority[g1]), int(m.geom_priority[g2])
    c1, c2 = int(m.geom_condim[g1]), int(m.geom_condim[g2])
    return c1 if p1 > p2 else c2 if p2 > p1 else max(c1, c2)


_EQ_ROWS = {
    int(mujoco.mjtEq.mjEQ_CONNECT): 3,
    int(mujoco.mjtEq.mjEQ_WELD): 6,
    int(mujoco.mjtEq.mjEQ_JOINT): 1,
    int(mujoco.mjtEq.mjEQ_TENDON): 1,
}


def constraints_per_world(m: mujoco.MjModel) -> int:
    """The most constraint rows one world of the model can have at once: every candidate pair's
    contacts at its rows, the equality constraints, a row per limited joint and tendon, and a row
    per dof or tendon with friction loss."""
    rows = 0
    explicit = {tuple(sorted((int(m.pair_geom1[i]), int(m.pair_geom2[i])))): int(m.pair_dim[i]) for i in range(m.npair)}
    for g1, g2 in candidate_pairs(m):
        condim = explicit.get((g1, g2), _pair_condim(m, g1, g2))
        rows += pair_contacts(m, g1, g2) * _rows_per_contact(m, condim)
    rows += sum(_EQ_ROWS.get(int(t), 0) for t in m.eq_type[: m.neq])
    rows += int(np.count_nonzero(m.jnt_limited[: m.njnt]))
    rows += int(np.count_nonzero(m.tendon_limited[: m.ntendon]))
    rows += int(np.count_nonzero(m.dof_frictionloss[: m.nv] > 0))
    rows += int(np.count_nonzero(m.tendon_frictionloss[: m.ntendon] > 0))
    return max(1, rows)
