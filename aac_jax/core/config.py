"""Training configuration: static fields and traced fields kept apart.

* :class:`TrainConfig` holds what changes the compiled program (sizes, loop
  counts, the env, the HER strategy).  It is frozen and hashable.
* :class:`Hyperparameters` holds what may differ between runs of one compiled
  program (learning rates, discount, adviser gains).  :func:`traced_hparams`
  turns it into the :class:`HParams` pytree that ``train(key, hparams)`` takes,
  so a sweep can ``jax.vmap`` over it.

Derived values (relabel probability, target entropy) are computed by functions,
never written back into a config.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Optional

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax import agents as agents_lib
from aac_jax.advising import adviser as adviser_lib
from aac_jax.advising.specs import IDENTITY, PAPER_EVAL, AdviserSpec, spec_of
from aac_jax.core.evaluate import SETTLE_BAND
from aac_jax.errors import BadInput

HER_STRATEGIES = ("none", "final", "future", "episode")
ACTIVATIONS = ("selu", "silu", "relu", "elu", "tanh")
CRITIC_LOSSES = ("huber", "mse")
MATMUL_PRECISIONS = ("default", "float32", "tensorfloat32", "bfloat16")
EVAL_MODES = ("auto", "lockstep", "separate")


@dataclasses.dataclass(frozen=True)
class Hyperparameters:
    """Traced settings: a batch of these runs in one compiled program."""

    gamma: float = 0.995
    """Discount factor; in [0, 1]."""
    tau: float = 0.005
    """Polyak factor of the target critics' soft update; in (0, 1]."""
    q_lr: float = 5e-4
    """Adam learning rate of the twin critics; > 0."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor; > 0."""
    agent_hyper: tuple = ()
    """The agent's own traced hyperparameters as ((field, value), ...), e.g. SAC's alpha_lr and initial_alpha: see `aac-jax train --help` under --agent-hyper."""
    her_relabel_prob: Optional[float] = None
    """Fraction of sampled transitions given a HER goal, in [0, 1]; None = k/(k+1) from her_k (0 when her='none')."""
    train_adviser: AdviserSpec = IDENTITY
    """The adviser used by the behaviour policy while training: PID (Kp, Ki, Kd, T) or another kind's spec."""
    eval_advisers: tuple[AdviserSpec, ...] = (IDENTITY, PAPER_EVAL)
    """Every adviser evaluated on the same weights (PID gains, or another kind's spec)."""

    def __post_init__(self):
        # 3-tuples, JSON lists and specs all become specs, so two configs that mean the same
        # adviser hash (and compile) the same.
        object.__setattr__(self, "train_adviser", spec_of(self.train_adviser))
        object.__setattr__(self, "eval_advisers", tuple(spec_of(g) for g in self.eval_advisers))
        object.__setattr__(self, "agent_hyper", tuple((str(k), v) for k, v in self.agent_hyper))


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Static settings of one training program (paper defaults, docs/method.md, training)."""

    env: str = "mass_spring_damper"
    """Registered env name (see `aac-jax envs`)."""
    variant: str = "paper"
    """Env variant: "paper" (the authors' constants) or another listed by `aac-jax envs`."""
    env_overrides: tuple = ()
    """Env config overrides as ((field, value), ...)."""
    algo: str = "sac"
    """The off-policy agent, a name registered in :mod:`aac_jax.agents` (sac, the paper's, by default)."""
    agent_settings: tuple = ()
    """The agent's own settings as ((field, value), ...): see `aac-jax train --help` under --agent-set."""
    total_steps: int = 52_000
    """Environment steps per run (52 "episodes" of 1000 steps); >= 1, a multiple of eval_interval."""
    learning_starts: int = 1000
    """Transitions collected before the first gradient update; >= 0."""
    random_warmup: bool = True
    """Act uniformly at random until learning starts."""
    batch_size: int = 64
    """Minibatch size of every gradient update; >= 1."""
    buffer_size: int = 1_000_000
    """Replay capacity in transitions, per run; >= 1."""
    updates_per_step: int = 1
    """Gradient updates per collection step (UTD ratio with one env); >= 1."""
    num_envs: int = 1
    """Envs each run collects from at once (Brax's and rejax's num_envs): every collection step
    adds num_envs transitions, then updates_per_step updates follow, so the update-to-data ratio is
    updates_per_step / num_envs. total_steps, eval_interval and buffer_size count transitions and
    must be multiples of it; >= 1."""
    hidden_sizes: tuple = (128, 128)
    """Hidden layer widths of actor and critics (plus the output layer: 3 layers); each >= 1."""
    activation: str = "selu"
    """Hidden activation: selu (authors' code), silu (paper text), relu, elu, tanh."""
    normalize_inputs: bool = False
    """Standardise the actor's and critics' inputs by the running mean and standard deviation of the
    learner's minibatches, clipped to +-5 (HER's Fetch recipe; aac_jax.agents.normalised)."""
    critic_loss: str = "huber"
    """Critic regression loss: huber (smooth L1, authors' code) or mse."""
    her: str = "future"
    """HER strategy: none, final, future or episode."""
    her_k: int = 4
    """Relabelled goals per real one (sets the relabel probability k/(k+1)); >= 1."""
    recompute_termination: bool = True
    """Recompute the done flag of relabelled transitions with the env's rule (the authors do not)."""
    advised_updates: bool = False
    """Feed the adviser's output, not the plain error, to the learning updates too."""
    eval_interval: int = 1000
    """Steps between evaluations; also the chunk length of run_chunk; >= 1, and it must divide total_steps."""
    eval_horizon: int = 1000
    """Fixed length of every evaluation episode (they do not stop at success); >= 1."""
    steady_state_window: int = 200
    """The sound steady-state error is the mean error over this many final steps; in [1, eval_horizon]."""
    eval_mode: str = "auto"
    """lockstep (each chunk's end weights evaluated alongside the next chunk's training; needs eval_horizon <= eval_interval), separate (a rollout after each chunk), or auto: lockstep on an accelerator where the horizon allows it (the paper sweep ran faster so on an H100), separate on a CPU (faster there; BENCHMARKS.md)."""
    settle_band: float = SETTLE_BAND
    """Settling band, as a fraction of the initial error; in (0, 1]."""
    scan_unroll: int = 1
    """Unroll factor of the training and evaluation scans; >= 1."""
    matmul_precision: str = "default"
    """Network matmuls: default (JAX's), float32 (full), tensorfloat32, or bfloat16 (bf16 inputs, f32 accumulation)."""
    hyper: Hyperparameters = Hyperparameters()
    """The traced settings (defaults of every run of this program)."""


@struct.dataclass
class HParams:
    """The traced settings as a pytree of arrays (vmappable)."""

    gamma: jax.Array
    tau: jax.Array
    q_lr: jax.Array
    actor_lr: jax.Array
    her_relabel_prob: jax.Array
    agent: Any
    """The agent's own traced hyperparameters (its ``Hyper`` as float32 leaves; ``()`` for none)."""
    train_adviser: adviser_lib.Adviser
    """A PIDAdviser, or the one other kind of every adviser of the program."""
    eval_advisers: adviser_lib.Adviser
    """The evaluation advisers stacked (leading axis), of the training adviser's kind."""


def lockstep_evaluation(config: TrainConfig) -> bool:
    """Whether the program evaluates in lockstep with training (``eval_mode``, resolved)."""
    # auto on an accelerator: lockstep.  A one-program MSD benchmark on an H100 ran separate
    # rollouts a little faster, but the paper's sweep, timed both ways on one H100, ran faster in
    # lockstep on every env, the quadcopter twice as fast (BENCHMARKS.md, "The second lease").
    if config.eval_mode == "auto":
        return jax.default_backend() != "cpu" and config.eval_horizon <= config.eval_interval // config.num_envs
    return config.eval_mode == "lockstep"


def relabel_probability(config: TrainConfig, hyper: Optional[Hyperparameters] = None) -> float:
    """The HER relabel probability implied by the config."""
    hyper = hyper or config.hyper
    if config.her == "none":
        return 0.0
    if hyper.her_relabel_prob is not None:
        return float(hyper.her_relabel_prob)
    return config.her_k / (config.her_k + 1.0)


def _advisers(hyper: Hyperparameters, also=(), make=None):
    """Every adviser of ``hyper`` (the training one first) made by ``make(spec, kind)``, all as one
    kind so they batch together, with every spec of ``also`` counted (the other runs of a batch of
    HParams); ``make`` defaults to the pure check, which builds nothing."""
    from aac_jax.advising import registry

    make = make or registry.check
    kind = adviser_lib.common_kind((hyper.train_adviser,) + tuple(hyper.eval_advisers) + tuple(also))
    made = []
    for what, spec in [("train adviser", hyper.train_adviser)] + [("eval adviser", g) for g in hyper.eval_advisers]:
        try:
            made.append(make(spec, kind))
        except ValueError as err:
            raise BadInput(
                f"{what}: {err} (the training and evaluation advisers of one program are built as one kind)"
            ) from None
    return made


def traced_hparams(config: TrainConfig, hyper: Optional[Hyperparameters] = None, batch_with=()) -> HParams:
    """Turn (static config, Python hyperparameters) into the traced HParams pytree.

    ``batch_with``: the adviser specs of every run this one is stacked with (``stack_hparams``),
    so that all of them are built as one adviser kind (a PID beside an adaptive adviser becomes
    an adaptive adviser that does not adapt)."""
    if hyper is None:
        hyper = config.hyper  # make_train checked it, with the config
    else:  # a run of the batch path: the same checks as the config's own hyperparameters
        _need(
            isinstance(hyper, Hyperparameters),
            f"traced_hparams takes a Hyperparameters (Hyperparameters(gamma=...)), got {_kind(hyper)}",
        )
        _validate_hyper(config.algo, hyper)
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    train_adviser, *eval_advisers = _advisers(hyper, batch_with, adviser_lib.build)
    return HParams(
        gamma=f32(hyper.gamma),
        tau=f32(hyper.tau),
        q_lr=f32(hyper.q_lr),
        actor_lr=f32(hyper.actor_lr),
        her_relabel_prob=f32(relabel_probability(config, hyper)),
        agent=agents_lib.traced_hyper(config.algo, hyper.agent_hyper),
        train_adviser=train_adviser,
        eval_advisers=adviser_lib.stack(eval_advisers),
    )


def stack_hparams(items: list[HParams]) -> HParams:
    """Stack HParams along a new leading axis, for jax.vmap(train)(keys, hparams)."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *items)


def _need(cond, msg):
    if not cond:
        raise BadInput(msg)


def _kind(value) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:57] + '...'}"


def validate(config: TrainConfig) -> None:
    """Raise BadInput with a clear message on any inconsistent setting."""
    _need(isinstance(config, TrainConfig), f"a training run takes a TrainConfig, got {_kind(config)}")
    _need(
        isinstance(config.hyper, Hyperparameters),
        f"hyper must be a Hyperparameters (TrainConfig(hyper=Hyperparameters(gamma=...))), got {_kind(config.hyper)}",
    )
    _need(
        isinstance(config.hidden_sizes, (tuple, list)),
        f"hidden_sizes is one width per hidden layer, e.g. (128, 128), got {_kind(config.hidden_sizes)}",
    )
    _validate_static(config)
    _validate_hyper(config.algo, config.hyper)


INT32_MAX = 2**31 - 1
"""The largest step count, buffer size or batch the training program can index (its counters are int32)."""


def _validate_static(config: TrainConfig) -> None:
    need = _need
    need(config.her in HER_STRATEGIES, f"unknown HER strategy {config.her!r}; valid: {', '.join(HER_STRATEGIES)}")
    need(config.activation in ACTIVATIONS, f"unknown activation {config.activation!r}; valid: {', '.join(ACTIVATIONS)}")
    need(
        config.matmul_precision in MATMUL_PRECISIONS,
        f"unknown matmul precision {config.matmul_precision!r}; valid: {', '.join(MATMUL_PRECISIONS)}",
    )
    need(config.eval_mode in EVAL_MODES, f"unknown eval mode {config.eval_mode!r}; valid: {', '.join(EVAL_MODES)}")
    need(
        config.eval_mode != "lockstep" or config.eval_horizon * max(config.num_envs, 1) <= config.eval_interval,
        f"eval_mode lockstep needs eval_horizon ({config.eval_horizon}) <= eval_interval / num_envs "
        f"({config.eval_interval} / {config.num_envs}): the evaluation steps once per collection step",
    )
    need(
        config.critic_loss in CRITIC_LOSSES,
        f"unknown critic loss {config.critic_loss!r}; valid: {', '.join(CRITIC_LOSSES)}",
    )
    for name in (
        "total_steps",
        "batch_size",
        "buffer_size",
        "updates_per_step",
        "num_envs",
        "eval_interval",
        "eval_horizon",
        "steady_state_window",
        "scan_unroll",
    ):
        value = getattr(config, name)
        # total_steps has its own bound, the duration a run could take (run.driver.check_duration)
        top = float("inf") if name == "total_steps" else INT32_MAX
        need(
            isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= top,
            f"{name} must be an integer in [1, {INT32_MAX:,}] (the program counts in int32), got {value!r}"
            if top == INT32_MAX
            else f"{name} must be a positive integer, got {value!r}",
        )
    need(
        "variant" not in dict(config.env_overrides),
        "choose the env variant with variant (--variant), not an env override",
    )
    names = [name for name, _ in config.env_overrides]
    twice = sorted({name for name in names if names.count(name) > 1})
    need(not twice, f"each env setting is given once, got {', '.join(twice)} more than once (--env-set)")
    for name, low in (("her_k", 1), ("learning_starts", 0)):
        value = getattr(config, name)
        need(
            isinstance(value, int) and not isinstance(value, bool) and low <= value <= INT32_MAX,
            f"{name} must be an integer in [{low}, {INT32_MAX:,}] (the program counts in int32), got {value!r}",
        )
    agents_lib.settings(config.algo, config.agent_settings)  # a known agent with valid settings
    need(
        config.total_steps % config.eval_interval == 0,
        f"total_steps ({config.total_steps}) must be a multiple of eval_interval ({config.eval_interval})",
    )
    for name in ("eval_interval", "buffer_size"):
        need(
            getattr(config, name) % config.num_envs == 0,
            f"{name} ({getattr(config, name)}) must be a multiple of num_envs ({config.num_envs}): each collection "
            "step adds num_envs transitions",
        )
    need(
        config.steady_state_window <= config.eval_horizon,
        f"steady_state_window ({config.steady_state_window}) must not exceed eval_horizon ({config.eval_horizon})",
    )
    need(
        all(isinstance(h, int) and h >= 1 for h in config.hidden_sizes) and len(config.hidden_sizes) >= 1,
        f"hidden_sizes must be positive integers, got {config.hidden_sizes!r}",
    )
    need(
        isinstance(config.settle_band, (int, float)) and 0 < config.settle_band <= 1,
        f"settle_band must be in (0, 1], got {config.settle_band!r}",
    )


def _validate_hyper(algo: str, hyper: Hyperparameters) -> None:
    need = _need
    for name in ("gamma", "tau", "q_lr", "actor_lr"):
        value = getattr(hyper, name)
        need(isinstance(value, (int, float)) and math.isfinite(value), f"{name} must be a finite number, got {value!r}")
    need(0.0 <= hyper.gamma <= 1.0, f"gamma must be in [0, 1], got {hyper.gamma}")
    need(0.0 < hyper.tau <= 1.0, f"tau must be in (0, 1], got {hyper.tau}")
    for name in ("q_lr", "actor_lr"):
        need(getattr(hyper, name) > 0, f"{name} must be > 0, got {getattr(hyper, name)}")
    agents_lib.hyper(algo, hyper.agent_hyper)  # the agent's own, checked by the agent
    if hyper.her_relabel_prob is not None:
        need(
            isinstance(hyper.her_relabel_prob, (int, float)) and 0.0 <= hyper.her_relabel_prob <= 1.0,
            f"her_relabel_prob must be in [0, 1], got {hyper.her_relabel_prob!r}",
        )
    need(len(hyper.eval_advisers) >= 1, "at least one evaluation adviser is needed")
    _advisers(hyper)  # every adviser can be built, as one kind (checked in pure Python: no JAX array is made)


def to_dict(config: TrainConfig) -> dict:
    """A JSON-ready dict of the config."""
    return dataclasses.asdict(config)


def tuplify(value):
    """JSON lists (and dicts) as nested tuples, so a loaded config hashes like the one saved."""
    if isinstance(value, list):
        return tuple(tuplify(v) for v in value)
    if isinstance(value, dict):
        return tuple((k, tuplify(v)) for k, v in value.items())
    return value


def from_dict(data: dict) -> TrainConfig:
    """Inverse of :func:`to_dict` (JSON lists become tuples).

    Configs saved before the agent protocol load too: their update path is the one that is left
    (one whose shared_actor_pass was false is refused), and initial_log_std becomes a SAC setting.
    So do configs from before agents owned their traced hyperparameters: a SAC run's alpha_lr and
    initial_alpha move into agent_hyper where they differ from SAC's defaults (other agents never
    read them)."""
    data = dict(data)
    if data.pop("shared_actor_pass", True) is not True:
        raise BadInput("this config trained with shared_actor_pass false, an update path no longer offered")
    log_std = data.pop("initial_log_std", 0.0)
    if log_std != 0.0:
        data["agent_settings"] = list(data.get("agent_settings", [])) + [["initial_log_std", log_std]]
    hyper_data = dict(data.pop("hyper", {}))
    hyper_data["agent_hyper"] = list(hyper_data.get("agent_hyper", [])) + _moved_agent_hyper(
        data.get("algo", "sac"), hyper_data
    )
    hyper = Hyperparameters(**{k: tuplify(v) for k, v in hyper_data.items()})
    fields = {k: tuplify(v) for k, v in data.items()}
    return TrainConfig(hyper=hyper, **fields)


def _moved_agent_hyper(algo: str, hyper_data: dict) -> list:
    """Pop the SAC hyperparameters an old config kept among the shared ones; [(field, value)] of
    those that differ from the agent's defaults (a config at the defaults loads as a new one)."""
    old = {name: hyper_data.pop(name) for name in ("alpha_lr", "initial_alpha") if name in hyper_data}
    defaults = agents_lib.hyper(algo)
    return [
        [name, value]
        for name, value in old.items()
        if name in agents_lib.field_names(algo, "Hyper") and value != getattr(defaults, name)
    ]
