"""One whole AAC training run as one pure function.

``program = make_train(config)`` gives:

* ``program(key, hparams=None) -> (SACState, ChunkMetrics)``: the whole run, pure,
  so ``jax.jit(jax.vmap(program))(keys)`` trains many seeds (and, with a batch of
  ``hparams``, many adviser gains or learning rates) as one XLA program;
* ``program.init(key, hparams=None) -> RunnerState``,
  ``program.run_chunk(state, chunk_index) -> (RunnerState, ChunkMetrics)`` and
  ``program.finish(state) -> EvalMetrics``: the same steps in chunks of
  ``eval_interval`` steps, for progress, checkpoints and resume without recompiling.
  A chunk's ``eval`` field is the evaluation of the weights the chunk *started* with;
  :func:`align_chunks` turns the rows and ``finish`` into the table of ``train``.

Each environment step: act with the *training adviser* in front of the actor,
store the plain transition, auto-reset, then one (or ``updates_per_step``) SAC
update on a HER-relabelled minibatch.  The weights at the end of every chunk are
evaluated under every *evaluation adviser* on the env's fixed episodes.

Evaluation in lockstep (``eval_mode``: by default on an accelerator, where it is faster, and
not on a CPU, where it is not; it needs ``eval_horizon <= eval_interval``): the weights at the
end of chunk k are kept as a snapshot in the state, and their evaluation episodes
advance one step with every training step of chunk k+1, in the same batched env
step as the training env.  So the evaluation adds no sequential chain of its own;
only the last chunk's weights are evaluated after training, by the separate
rollout of :mod:`aac_jax.core.evaluate`.  With a longer horizon every chunk's weights
are evaluated by that rollout instead (``eval_mode="separate"``).  The metrics are the same
either way (tests/test_evaluate.py).

The step counter that indexes the replay ring is the scan's own counter, not part
of the batched state, so under ``vmap`` the ring write stays a shared
``dynamic_update_slice`` rather than a scatter.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import optax
from flax import struct

from aac_jax import envs as envs_lib
from aac_jax.core import config as config_lib
from aac_jax.core import evaluate as eval_lib
from aac_jax.core import her, replay
from aac_jax.core import observation as obs_lib
from aac_jax.core.sac import losses
from aac_jax.core.sac import networks as nets
from aac_jax.errors import BadInput
from aac_jax.xla import cpu_backend


@struct.dataclass
class SACState:
    """Parameters and optimiser states of the SAC learner."""

    actor_params: Any
    critic_params: Any
    target_critic_params: Any
    alpha: jax.Array
    actor_opt_state: Any
    critic_opt_state: Any
    alpha_opt_state: Any


@struct.dataclass
class TrainStats:
    """Sums accumulated over one chunk (reset at its start)."""

    episode_return: jax.Array
    episodes: jax.Array
    successes: jax.Array
    critic_loss: jax.Array
    actor_loss: jax.Array
    q_value: jax.Array
    entropy: jax.Array
    updates: jax.Array


@struct.dataclass
class LockstepEval:
    """An evaluation that runs alongside training: the flat (adviser x episode) grid of env states."""

    actor_params: Any
    """The snapshot of the actor being evaluated (the weights at the end of the last chunk)."""
    advisers: Any
    """The evaluation adviser of every grid entry (A x E)."""
    env_state: envs_lib.State
    """The grid's env states, leading axis A x E."""
    trace: eval_lib.MetricTrace
    """Per-step scalars so far, fields (eval_horizon, A x E)."""


@struct.dataclass
class RunnerState:
    """Everything one training run carries between steps."""

    sac: SACState
    env_state: envs_lib.State
    buffer: replay.ReplayBuffer
    key: jax.Array
    hparams: config_lib.HParams
    episode_return: jax.Array
    """Return of the training episode in progress."""
    stats: TrainStats
    evaluation: Optional[LockstepEval] = None
    """The evaluation in lockstep (None when evaluations are separate rollouts)."""


class ChunkMetrics(NamedTuple):
    """What each chunk reports; under vmap every field gains leading axes."""

    train_return: jax.Array
    """Mean return of the training episodes that ended in the chunk (NaN if none)."""
    train_episodes: jax.Array
    train_success_rate: jax.Array
    critic_loss: jax.Array
    actor_loss: jax.Array
    q_value: jax.Array
    alpha: jax.Array
    entropy: jax.Array
    eval: eval_lib.EvalMetrics
    """Per (evaluation adviser, evaluation episode); see the module docstring for which weights."""


class UpdateInfo(NamedTuple):
    critic_loss: jax.Array
    actor_loss: jax.Array
    q_value: jax.Array
    entropy: jax.Array


def _zero_stats() -> TrainStats:
    z = jnp.zeros((), jnp.float32)
    return TrainStats(z, z, z, z, z, z, z, z)


class TrainProgram(NamedTuple):
    """The functions of one compiled training program (see the module docstring)."""

    train: Callable
    init: Callable
    run_chunk: Callable
    update: Callable
    """update(state, key, num_inserted) -> RunnerState: one learner update alone, for cost measurements."""
    finish: Callable
    """finish(state) -> EvalMetrics: the evaluation of the state's weights (after the last chunk)."""
    config: config_lib.TrainConfig
    env: Any
    networks: nets.Networks
    num_chunks: int

    def __call__(self, key, hparams: Optional[config_lib.HParams] = None):
        return self.train(key, hparams)


def align_chunks(rows: list, final_eval) -> list:
    """Chunk rows as ``run_chunk`` gives them plus ``finish``'s metrics -> rows whose ``eval``
    belongs to the weights at the end of that chunk (the table ``train`` returns)."""
    evals = [r.eval for r in rows[1:]] + [final_eval]
    return [r._replace(eval=e) for r, e in zip(rows, evals)]


def _with_first(one, many):
    """Prepend one unbatched pytree to a batched one of the same structure."""
    return jax.tree.map(lambda a, b: jnp.concatenate([jnp.asarray(a)[None], b], axis=0), one, many)


def make_env(config: config_lib.TrainConfig):
    return envs_lib.make(config.env, variant=config.variant, **dict(config.env_overrides))


def make_train(config: config_lib.TrainConfig) -> TrainProgram:
    """Build the training program for ``config`` (validated here; errors are BadInput).

    On a CPU, the first call configures JAX's CPU backend if it has not started yet (one
    intra-op worker and our XLA flags: docs/cpu-backend.md), and warns if it has
    started unconfigured; importing aac_jax still changes nothing."""
    cpu_backend.ensure_configured()
    config_lib.validate(config)
    env = make_env(config)
    if config.buffer_size <= env.max_steps:
        raise BadInput(f"buffer_size ({config.buffer_size}) must exceed the env's episode limit ({env.max_steps})")
    networks = nets.make_networks(
        config.hidden_sizes,
        env.action_size,
        config.activation,
        config.initial_log_std,
        jnp.bfloat16 if config.matmul_precision == "bfloat16" else None,
    )
    input_size = obs_lib.input_size(env)
    entropy_target = config_lib.target_entropy(env.action_size)
    num_chunks = config.total_steps // config.eval_interval
    lockstep = config_lib.lockstep_evaluation(config)
    default_hparams = config_lib.traced_hparams(config)

    def resolve(hparams):
        return default_hparams if hparams is None else hparams

    # ---- learner -------------------------------------------------------------
    def sac_update(sac: SACState, batch: her.Batch, key, hp: config_lib.HParams):
        k_critic, k_actor = jax.random.split(key)
        if config.advised_updates:
            block, next_block = batch.synthetic_error, batch.next_synthetic_error
        else:
            block = batch.achieved_goal - batch.desired_goal
            next_block = batch.next_achieved_goal - batch.desired_goal
        x = obs_lib.extended(batch.observation, batch.achieved_goal, block)
        next_x = obs_lib.extended(batch.next_observation, batch.next_achieved_goal, next_block)

        if config.shared_actor_pass:
            # One actor pass over [next_x; x] serves the critic's target (a' ~ pi(s')) and the actor's
            # loss, whose gradient flows back through the same pass's VJP.
            batch_size = x.shape[0]
            policy, actor_vjp = jax.vjp(
                lambda p: networks.actor.apply(p, jnp.concatenate([next_x, x])), sac.actor_params
            )
            next_action, next_log_prob = nets.squash(policy[0][:batch_size], policy[1][:batch_size], k_critic)
            target = losses.bellman_target(
                sac.target_critic_params,
                sac.alpha,
                next_x,
                next_action,
                next_log_prob,
                batch.reward,
                batch.terminated,
                hp.gamma,
                networks,
            )
            (critic_loss, q_value), critic_grads = jax.value_and_grad(losses.critic_regression, has_aux=True)(
                sac.critic_params, x, batch.action, target, networks, config.critic_loss
            )
        else:
            (critic_loss, q_value), critic_grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
                sac.critic_params,
                sac.target_critic_params,
                sac.actor_params,
                sac.alpha,
                x,
                batch.action,
                batch.reward,
                next_x,
                batch.terminated,
                k_critic,
                hp.gamma,
                networks,
                config.critic_loss,
            )
        critic_tx = optax.adam(hp.q_lr)
        updates, critic_opt_state = critic_tx.update(critic_grads, sac.critic_opt_state, sac.critic_params)
        critic_params = optax.apply_updates(sac.critic_params, updates)

        if config.shared_actor_pass:
            own = jax.tree.map(lambda p: p[batch_size:], policy)
            (actor_loss, log_prob), policy_grads = jax.value_and_grad(losses.actor_objective, has_aux=True)(
                own, critic_params, sac.alpha, x, k_actor, networks
            )
            padded = jax.tree.map(lambda g: jnp.concatenate([jnp.zeros_like(g), g]), policy_grads)
            (actor_grads,) = actor_vjp(padded)
        else:
            (actor_loss, log_prob), actor_grads = jax.value_and_grad(losses.actor_loss, has_aux=True)(
                sac.actor_params, critic_params, sac.alpha, x, k_actor, networks
            )
        actor_tx = optax.adam(hp.actor_lr)
        updates, actor_opt_state = actor_tx.update(actor_grads, sac.actor_opt_state, sac.actor_params)
        actor_params = optax.apply_updates(sac.actor_params, updates)

        alpha_grad = jax.grad(losses.alpha_loss)(sac.alpha, log_prob, entropy_target)
        alpha_tx = optax.adam(hp.alpha_lr)
        updates, alpha_opt_state = alpha_tx.update(alpha_grad, sac.alpha_opt_state, sac.alpha)
        alpha = optax.apply_updates(sac.alpha, updates)

        target = optax.incremental_update(critic_params, sac.target_critic_params, hp.tau)
        new = SACState(actor_params, critic_params, target, alpha, actor_opt_state, critic_opt_state, alpha_opt_state)
        return new, UpdateInfo(critic_loss, actor_loss, q_value, -jnp.mean(log_prob))

    def learn(sac: SACState, buffer, key, hp, num_inserted):
        def one_update(carry, k):
            k_sample, k_update = jax.random.split(k)
            batch = her.sample(
                k_sample,
                buffer,
                num_inserted,
                config.batch_size,
                env,
                config.her,
                hp.her_relabel_prob,
                config.recompute_termination,
            )
            return sac_update(carry, batch, k_update, hp)

        if config.updates_per_step == 1:
            # No loop at UTD 1: one fewer nested while for XLA (see make_train's note on nesting).
            return one_update(sac, key)
        keys = jax.random.split(key, config.updates_per_step)
        sac, infos = jax.lax.scan(one_update, sac, keys)
        return sac, jax.tree.map(jnp.mean, infos)

    def skip_learn(sac, buffer, key, hp, num_inserted):
        z = jnp.zeros((), jnp.float32)
        return sac, UpdateInfo(z, z, z, z)

    # ---- one environment step -------------------------------------------------
    def env_step(state: RunnerState, step):
        hp = state.hparams
        next_key, k_act, k_random, k_reset, k_learn = jax.random.split(state.key, 5)
        current = state.env_state
        action, _ = nets.sample_action(networks, state.sac.actor_params, eval_lib.policy_input(current), k_act)
        if config.random_warmup and config.learning_starts > 0:
            random_action = jax.random.uniform(k_random, action.shape, minval=-1.0, maxval=1.0)
            action = jnp.where(step < config.learning_starts, random_action, action)
        evaluation = state.evaluation
        if evaluation is None:
            nxt = env.step(current, action, hp.train_adviser)
        else:
            nxt, evaluation = lockstep_step(evaluation, current, action, hp.train_adviser, step)
        transition = replay.Transition(
            observation=current.obs.observation,
            achieved_goal=current.obs.achieved_goal,
            desired_goal=current.obs.desired_goal,
            synthetic_error=current.synthetic_error,
            action=action,
            next_observation=nxt.obs.observation,
            next_achieved_goal=nxt.obs.achieved_goal,
            next_synthetic_error=nxt.synthetic_error,
            terminated=nxt.terminated,
        )
        buffer = replay.insert(state.buffer, transition, step, nxt.done)
        episode_return = state.episode_return + nxt.reward
        done = nxt.done.astype(jnp.float32)
        num_inserted = step + 1
        sac, info = jax.lax.cond(
            num_inserted >= max(config.learning_starts, 1),
            learn,
            skip_learn,
            state.sac,
            buffer,
            k_learn,
            hp,
            num_inserted,
        )
        learned = (num_inserted >= max(config.learning_starts, 1)).astype(jnp.float32)
        s = state.stats
        stats = TrainStats(
            episode_return=s.episode_return + done * episode_return,
            episodes=s.episodes + done,
            successes=s.successes + done * nxt.success.astype(jnp.float32),
            critic_loss=s.critic_loss + info.critic_loss,
            actor_loss=s.actor_loss + info.actor_loss,
            q_value=s.q_value + info.q_value,
            entropy=s.entropy + info.entropy,
            updates=s.updates + learned,
        )
        return RunnerState(
            sac=sac,
            env_state=env.auto_reset(nxt, k_reset, hp.train_adviser),
            buffer=buffer,
            key=next_key,
            hparams=hp,
            episode_return=jnp.where(nxt.done, 0.0, episode_return),
            stats=stats,
            evaluation=evaluation,
        ), None

    # ---- the evaluation in lockstep --------------------------------------------
    def lockstep_step(evaluation: LockstepEval, current, action, train_adviser, step):
        """One env step of the training env and of the whole evaluation grid, as one batch."""
        grid = evaluation.env_state
        eval_action = nets.deterministic_action(networks, evaluation.actor_params, eval_lib.policy_input(grid))
        stepped = jax.vmap(env.step)(
            _with_first(current, grid),
            _with_first(action, eval_action),
            _with_first(train_adviser, evaluation.advisers),
        )
        nxt = jax.tree.map(lambda x: x[0], stepped)
        grid = jax.tree.map(lambda x: x[1:], stepped)
        t = step % config.eval_interval
        row = eval_lib.metric_trace(eval_lib.record(env, grid))
        if config.eval_horizon == config.eval_interval:
            index = t
        else:  # past the horizon the grid runs on unrecorded; its last row stays as written
            index = jnp.minimum(t, config.eval_horizon - 1)
            row = jax.tree.map(
                lambda new, buf: jnp.where(t < config.eval_horizon, new, buf[index]), row, evaluation.trace
            )
        trace = jax.tree.map(
            lambda buf, r: jax.lax.dynamic_update_index_in_dim(buf, r, index, 0), evaluation.trace, row
        )
        return nxt, evaluation.replace(env_state=grid, trace=trace)

    def start_evaluation(actor_params, eval_advisers) -> LockstepEval:
        """The grid at the start of its episodes, evaluating ``actor_params``."""
        advisers, episodes = eval_lib.evaluation_grid(env, eval_advisers)
        grid = jax.vmap(env.eval_reset)(episodes, advisers)
        row = eval_lib.metric_trace(eval_lib.record(env, grid))
        trace = jax.tree.map(lambda r: jnp.zeros((config.eval_horizon,) + r.shape, r.dtype), row)
        return LockstepEval(actor_params=actor_params, advisers=advisers, env_state=grid, trace=trace)

    # ---- public functions -------------------------------------------------------
    def init(key, hparams: Optional[config_lib.HParams] = None) -> RunnerState:
        hp = resolve(hparams)
        k_params, k_env, k_run = jax.random.split(key, 3)
        actor_params, critic_params = nets.init_params(networks, k_params, input_size, env.action_size)
        alpha = jnp.asarray(hp.initial_alpha, jnp.float32)
        sac = SACState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=critic_params,
            alpha=alpha,
            actor_opt_state=optax.adam(hp.actor_lr).init(actor_params),
            critic_opt_state=optax.adam(hp.q_lr).init(critic_params),
            alpha_opt_state=optax.adam(hp.alpha_lr).init(alpha),
        )
        env_state = env.reset(k_env, hp.train_adviser)
        g = env_state.obs
        example = replay.Transition(
            observation=g.observation,
            achieved_goal=g.achieved_goal,
            desired_goal=g.desired_goal,
            synthetic_error=env_state.synthetic_error,
            action=jnp.zeros((env.action_size,), jnp.float32),
            next_observation=g.observation,
            next_achieved_goal=g.achieved_goal,
            next_synthetic_error=env_state.synthetic_error,
            terminated=env_state.terminated,
        )
        return RunnerState(
            sac=sac,
            env_state=env_state,
            buffer=replay.init(config.buffer_size, example),
            key=k_run,
            hparams=hp,
            episode_return=jnp.zeros((), jnp.float32),
            stats=_zero_stats(),
            evaluation=start_evaluation(actor_params, hp.eval_advisers) if lockstep else None,
        )

    def finish(state: RunnerState) -> eval_lib.EvalMetrics:
        return eval_lib.evaluate(
            env,
            networks,
            state.sac.actor_params,
            state.hparams.eval_advisers,
            config.eval_horizon,
            config.steady_state_window,
            config.settle_band,
            config.scan_unroll,
        )

    def lockstep_metrics(state: RunnerState) -> eval_lib.EvalMetrics:
        return eval_lib.grid_metrics(
            env, state.hparams.eval_advisers, state.evaluation.trace, config.steady_state_window, config.settle_band
        )

    def chunk_metrics(state: RunnerState, evaluation: eval_lib.EvalMetrics) -> ChunkMetrics:
        s = state.stats
        per_update = lambda v: v / jnp.maximum(s.updates, 1.0)  # noqa: E731
        return ChunkMetrics(
            train_return=jnp.where(s.episodes > 0, s.episode_return / jnp.maximum(s.episodes, 1.0), jnp.nan),
            train_episodes=s.episodes,
            train_success_rate=jnp.where(s.episodes > 0, s.successes / jnp.maximum(s.episodes, 1.0), jnp.nan),
            critic_loss=per_update(s.critic_loss),
            actor_loss=per_update(s.actor_loss),
            q_value=per_update(s.q_value),
            alpha=state.sac.alpha,
            entropy=per_update(s.entropy),
            eval=evaluation,
        )

    def next_evaluation(state: RunnerState) -> RunnerState:
        """Snapshot the current weights as the next evaluation in lockstep."""
        return state.replace(evaluation=start_evaluation(state.sac.actor_params, state.hparams.eval_advisers))

    def run_chunk(state: RunnerState, chunk_index) -> tuple[RunnerState, ChunkMetrics]:
        """Train one chunk; its ``eval`` is of the weights it started with (see align_chunks)."""
        first_step = jnp.asarray(chunk_index, jnp.int32) * config.eval_interval
        steps = first_step + jnp.arange(config.eval_interval, dtype=jnp.int32)
        state = state.replace(stats=_zero_stats())
        if not lockstep:
            evaluation = finish(state)
        state, _ = jax.lax.scan(env_step, state, steps, unroll=config.scan_unroll)
        if lockstep:
            evaluation = lockstep_metrics(state)
            metrics = chunk_metrics(state, evaluation)
            return next_evaluation(state), metrics
        return state, chunk_metrics(state, evaluation)

    def update(state: RunnerState, key, num_inserted) -> RunnerState:
        sac, _ = learn(state.sac, state.buffer, key, state.hparams, num_inserted)
        return state.replace(sac=sac)

    def train(key, hparams: Optional[config_lib.HParams] = None):
        """The whole run as one scan over every step; each chunk's end evaluates under a cond.

        One flat loop rather than a loop of chunks around a loop of steps keeps the
        program's loop nest as shallow as run_chunk's.
        """
        state = init(key, hparams)
        template = jax.eval_shape(lambda st: chunk_metrics(st, finish(st)), state)
        table = jax.tree.map(lambda t: jnp.zeros((num_chunks,) + t.shape, t.dtype), template)

        def evaluate_chunk(args):
            carry, rows, step = args
            index = step // config.eval_interval
            if lockstep:  # the evaluation of the weights this chunk started with; realigned below
                metrics = chunk_metrics(carry, lockstep_metrics(carry))
                carry = next_evaluation(carry)
            else:
                metrics = chunk_metrics(carry, finish(carry))
            rows = jax.tree.map(lambda r, m: jax.lax.dynamic_update_index_in_dim(r, m, index, 0), rows, metrics)
            return carry.replace(stats=_zero_stats()), rows, step

        def body(carry, step):
            state, rows = carry
            state, _ = env_step(state, step)
            chunk_end = (step + 1) % config.eval_interval == 0
            state, rows, _ = jax.lax.cond(chunk_end, evaluate_chunk, lambda args: args, (state, rows, step))
            return (state, rows), None

        steps = jnp.arange(config.total_steps, dtype=jnp.int32)
        (state, table), _ = jax.lax.scan(body, (state, table), steps, unroll=config.scan_unroll)
        if lockstep:
            final = finish(state)
            evals = jax.tree.map(lambda rows, last: jnp.concatenate([rows[1:], last[None]], axis=0), table.eval, final)
            table = table._replace(eval=evals)
        return state.sac, table

    if config.matmul_precision in ("float32", "tensorfloat32"):
        train, init, run_chunk, update, finish = (
            _with_precision(f, config.matmul_precision) for f in (train, init, run_chunk, update, finish)
        )
    return TrainProgram(
        train=train,
        init=init,
        run_chunk=run_chunk,
        update=update,
        finish=finish,
        config=config,
        env=env,
        networks=networks,
        num_chunks=num_chunks,
    )


def _with_precision(fn, precision: str):
    """``fn`` traced under ``jax.default_matmul_precision(precision)``, which sets every dot it traces."""

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with jax.default_matmul_precision(precision):
            return fn(*args, **kwargs)

    return wrapped
