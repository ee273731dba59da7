"""One whole AAC training run as one pure function, for any off-policy agent.

``program = make_train(config)`` gives:

* ``program(key, hparams=None) -> (agent state, ChunkMetrics)``: the whole run, pure,
  so ``jax.jit(jax.vmap(program))(keys)`` trains many seeds (and, with a batch of
  ``hparams``, many adviser gains or learning rates) as one XLA program;
* ``program.init(key, hparams=None) -> RunnerState``,
  ``program.run_chunk(state, chunk_index) -> (RunnerState, ChunkMetrics)`` and
  ``program.finish(state) -> EvalMetrics``: the same steps in chunks of
  ``eval_interval`` steps, for progress, checkpoints and resume without recompiling.
  A chunk's ``eval`` field is the evaluation of the weights the chunk *started* with;
  :func:`align_chunks` turns the rows and ``finish`` into the table of ``train``.

The learner is the agent ``config.algo`` names (SAC, the paper's, or TD3:
:mod:`aac_jax.agents`); this module knows it only through the agent protocol.

Each environment step: act with the *training adviser* in front of the actor,
store the plain transition, auto-reset, then one (or ``updates_per_step``) agent
update on a HER-relabelled minibatch.  The weights at the end of every chunk are
evaluated under every *evaluation adviser* on the env's fixed episodes.

Evaluation in lockstep (``eval_mode="lockstep"``, and what ``"auto"`` means on an accelerator: the
paper sweep ran faster so on an H100; it needs ``eval_horizon <= eval_interval``): the weights at the
end of chunk k are kept as a snapshot in the state, and their evaluation episodes
advance one step with every training step of chunk k+1, in the same batched env
step as the training env.  So the evaluation adds no sequential chain of its own;
only the last chunk's weights are evaluated after training, by the separate
rollout of :mod:`aac_jax.core.evaluate` (where the lockstep grid lives too).  With ``eval_mode="separate"`` (and
``"auto"`` on a CPU, where it measured faster), and whenever the horizon is longer, every chunk's weights are evaluated by that
rollout instead.  The metrics are the same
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

from aac_jax import agents as agents_lib
from aac_jax import envs as envs_lib
from aac_jax.agents.base import LearnBatch, Metrics, NetworkSpec
from aac_jax.agents.normalised import Normalised
from aac_jax.core import config as config_lib
from aac_jax.core import evaluate as eval_lib
from aac_jax.core import her, replay, run_state
from aac_jax.core import observation as obs_lib
from aac_jax.core.run_state import VALUE_SCALE_FLOOR, ChunkMetrics, RunnerState, TrainStats  # noqa: F401 (re-exported)
from aac_jax.errors import BadInput
from aac_jax.xla import cpu_backend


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
    agent: Any
    """The agent (:mod:`aac_jax.agents.base`); ``agent.policy(actor_params)`` is the trained policy."""
    num_chunks: int

    def __call__(self, key, hparams: Optional[config_lib.HParams] = None):
        return self.train(key, hparams)


class _Parts(NamedTuple):
    """The static pieces every function of one program closes over."""

    config: config_lib.TrainConfig
    env: Any
    agent: Any
    lockstep: bool
    num_chunks: int
    default_hparams: config_lib.HParams


def align_chunks(rows: list, final_eval) -> list:
    """Chunk rows as ``run_chunk`` gives them plus ``finish``'s metrics -> rows whose ``eval``
    belongs to the weights at the end of that chunk (the table ``train`` returns)."""
    evals = [r.eval for r in rows[1:]] + [final_eval]
    return [r._replace(eval=e) for r, e in zip(rows, evals)]


def make_env(config: config_lib.TrainConfig):
    return envs_lib.make(config.env, variant=config.variant, **dict(config.env_overrides))


def make_agent(config: config_lib.TrainConfig, action_size: int):
    """The agent ``config.algo`` names, with the config's network settings."""
    spec = NetworkSpec(
        hidden_sizes=tuple(config.hidden_sizes),
        activation=config.activation,
        critic_loss=config.critic_loss,
        dtype=jnp.bfloat16 if config.matmul_precision == "bfloat16" else None,
    )
    agent = agents_lib.make(config.algo, config.agent_settings, spec, action_size)
    return Normalised(agent) if config.normalize_inputs else agent


# ---- learning --------------------------------------------------------------------------------


def transition(current, action, nxt) -> replay.Transition:
    """The plain transition from env state ``current`` by ``action`` to ``nxt``, as the buffer stores it."""
    return replay.Transition(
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


def learner_batch(config: config_lib.TrainConfig, batch: her.Batch) -> LearnBatch:
    """The extended observations the learner sees: with the plain error, or the adviser's (advised_updates)."""
    if config.advised_updates:
        block, next_block = batch.synthetic_error, batch.next_synthetic_error
    else:
        block = batch.achieved_goal - batch.desired_goal
        next_block = batch.next_achieved_goal - batch.desired_goal
    return LearnBatch(
        x=obs_lib.extended(batch.observation, batch.achieved_goal, block),
        action=batch.action,
        reward=batch.reward,
        next_x=obs_lib.extended(batch.next_observation, batch.next_achieved_goal, next_block),
        terminated=batch.terminated,
    )


def _learn(p: _Parts, agent_state, buffer, key, hp, num_inserted):
    config = p.config

    def one_update(carry, k):
        k_sample, k_update = jax.random.split(k)
        batch = her.sample(
            k_sample,
            buffer,
            num_inserted,
            config.batch_size,
            p.env,
            config.her,
            hp.her_relabel_prob,
            config.recompute_termination,
        )
        carry, metrics = p.agent.update(carry, learner_batch(config, batch), k_update, hp)
        return carry, (Metrics(metrics), jnp.max(jnp.abs(batch.reward)))

    if config.updates_per_step == 1:
        # No loop at UTD 1: one fewer nested while for XLA (see the note on nesting in _train).
        agent_state, (info, reward) = one_update(agent_state, key)
        return agent_state, info, reward
    keys = jax.random.split(key, config.updates_per_step)
    agent_state, (infos, rewards) = jax.lax.scan(one_update, agent_state, keys)
    return agent_state, jax.tree.map(jnp.mean, infos), jnp.max(rewards)


class _Envs(NamedTuple):
    """How one collection step handles its envs: the calls of one env, or of ``num_envs`` side by
    side (vmapped over the env axis, the agent and the adviser shared).  With one env the calls are
    the plain ones, so its program is the single-env program, op for op."""

    act: Callable
    step: Callable
    auto_reset: Callable
    insert: Callable
    total: Callable
    """Sum over the envs (the identity for one)."""
    largest: Callable


def _envs(p: _Parts) -> _Envs:
    n, env = p.config.num_envs, p.env
    if n == 1:
        return _Envs(p.agent.act, env.step, env.auto_reset, lambda b, c, a, x, step: replay.insert(
            b, transition(c, a, x), step, x.done), lambda v: v, jnp.abs)  # fmt: skip

    def act(agent_state, x, key):
        return jax.vmap(p.agent.act, in_axes=(None, 0, 0))(agent_state, x, jax.random.split(key, n))

    def auto_reset(state, key, adviser):
        return jax.vmap(env.auto_reset, in_axes=(0, 0, None))(state, jax.random.split(key, n), adviser)

    def insert(buffer, current, action, nxt, step):
        return replay.insert_lanes(buffer, jax.vmap(transition)(current, action, nxt), step, nxt.done)

    return _Envs(act, jax.vmap(env.step, in_axes=(0, 0, None)), auto_reset, insert, jnp.sum,
                 lambda v: jnp.max(jnp.abs(v)))  # fmt: skip


def _any_bits(mask: jax.Array) -> jax.Array:
    """The OR of an int32 mask over all its elements (the envs of one collection step)."""
    return jax.lax.reduce(jnp.reshape(mask, (-1,)), jnp.int32(0), jax.lax.bitwise_or, (0,))


def _steps_per_chunk(config: config_lib.TrainConfig) -> int:
    """Collection steps per chunk: ``eval_interval`` transitions, ``num_envs`` at a time."""
    return config.eval_interval // config.num_envs


def _env_step(p: _Parts, state: RunnerState, step):
    """One collection step of training (``num_envs`` env steps, and one of the lockstep evaluation),
    then the learner's update.  ``step`` counts collection steps."""
    config, env, hp, envs = p.config, p.env, state.hparams, _envs(p)
    next_key, k_act, k_random, k_reset, k_learn = jax.random.split(state.key, 5)
    current = state.env_state
    action = envs.act(state.agent, eval_lib.policy_input(current), k_act)
    if config.random_warmup and config.learning_starts > 0:
        random_action = jax.random.uniform(k_random, action.shape, minval=-1.0, maxval=1.0)
        action = jnp.where(step * config.num_envs < config.learning_starts, random_action, action)
    evaluation = state.evaluation
    if evaluation is None:
        nxt = envs.step(current, action, hp.train_adviser)
    else:
        interval = _steps_per_chunk(config)
        nxt, evaluation = eval_lib.lockstep_step(
            env, p.agent.policy, evaluation, current, action, hp.train_adviser, step % interval,
            config.eval_horizon, interval, lanes=0 if config.num_envs == 1 else config.num_envs,
        )  # fmt: skip
    buffer = envs.insert(state.buffer, current, action, nxt, step)
    episode_return = state.episode_return + nxt.reward
    done = nxt.done.astype(jnp.float32)
    num_inserted = step + 1  # per env
    learning = num_inserted * config.num_envs >= max(config.learning_starts, 1)
    s = state.stats
    no_update = jax.tree.map(jnp.zeros_like, s.agent)
    skip = lambda agent_state, *_: (agent_state, no_update, jnp.zeros((), jnp.float32))  # noqa: E731
    agent_state, info, batch_reward = jax.lax.cond(
        learning, functools.partial(_learn, p), skip, state.agent, buffer, k_learn, hp, num_inserted
    )
    stats = TrainStats(
        episode_return=s.episode_return + envs.total(done * episode_return),
        episodes=s.episodes + envs.total(done),
        successes=s.successes + envs.total(done * nxt.success.astype(jnp.float32)),
        agent=jax.tree.map(jnp.add, s.agent, info),
        updates=s.updates + learning.astype(jnp.float32),
        physics_overflow=jnp.bitwise_or(s.physics_overflow, _any_bits(env.physics_overflow(nxt.data))),
    )
    return RunnerState(
        agent=agent_state,
        env_state=envs.auto_reset(nxt, k_reset, hp.train_adviser),
        buffer=buffer,
        key=next_key,
        hparams=hp,
        episode_return=jnp.where(nxt.done, 0.0, episode_return),
        stats=stats,
        evaluation=evaluation,
        reward_scale=jnp.maximum(state.reward_scale, jnp.maximum(envs.largest(nxt.reward), batch_reward)),
    ), None


# ---- the program's public functions ----------------------------------------------------------


def _start_evaluation(p: _Parts, state: RunnerState) -> Optional[eval_lib.LockstepEval]:
    """The lockstep evaluation of the state's current weights (None when evaluations are separate)."""
    if not p.lockstep:
        return None
    return eval_lib.start_lockstep(p.env, state.agent.actor_params, state.hparams.eval_advisers, p.config.eval_horizon)


def _init(p: _Parts, key, hparams: Optional[config_lib.HParams] = None) -> RunnerState:
    hp = p.default_hparams if hparams is None else hparams
    k_params, k_env, k_run = jax.random.split(key, 3)
    agent_state = p.agent.init(k_params, obs_lib.input_size(p.env), hp)
    n = p.config.num_envs
    if n == 1:
        env_state = p.env.reset(k_env, hp.train_adviser)
        one = env_state
    else:
        env_state = jax.vmap(p.env.reset, in_axes=(0, None))(jax.random.split(k_env, n), hp.train_adviser)
        one = jax.tree.map(lambda x: x[0], env_state)
    example = transition(one, jnp.zeros((p.env.action_size,), jnp.float32), one)
    buffer = replay.init(p.config.buffer_size, example, lanes=0 if n == 1 else n)
    # the names and shapes of what the agent's update reports (traced abstractly, nothing runs)
    reported = jax.eval_shape(functools.partial(_learn, p), agent_state, buffer, k_run, hp, 1)[1]
    state = RunnerState(
        agent=agent_state,
        env_state=env_state,
        buffer=buffer,
        key=k_run,
        hparams=hp,
        episode_return=jnp.zeros(() if n == 1 else (n,), jnp.float32),
        stats=run_state.zero_stats(reported),
        reward_scale=jnp.zeros((), jnp.float32),
    )
    return state.replace(evaluation=_start_evaluation(p, state))


def _finish(p: _Parts, state: RunnerState) -> eval_lib.EvalMetrics:
    c = p.config
    return eval_lib.evaluate(
        p.env,
        p.agent.policy(state.agent.actor_params),
        state.hparams.eval_advisers,
        c.eval_horizon,
        c.steady_state_window,
        c.settle_band,
        c.scan_unroll,
    )


def _lockstep_metrics(p: _Parts, state: RunnerState) -> eval_lib.EvalMetrics:
    c = p.config
    advisers, trace = state.hparams.eval_advisers, state.evaluation.trace
    return eval_lib.grid_metrics(p.env, advisers, trace, c.steady_state_window, c.settle_band)


def agent_report(agent, state, means: Metrics) -> Metrics:
    """What the agent reports for a chunk: its ``report(state, means)``, or the means without one."""
    report = getattr(agent, "report", None)
    return Metrics(report(state, means) if report is not None else means)


def _chunk_metrics(p: _Parts, state: RunnerState, evaluation: eval_lib.EvalMetrics) -> ChunkMetrics:
    s = state.stats
    means = jax.tree.map(lambda v: v / jnp.maximum(s.updates, 1.0), s.agent)
    return ChunkMetrics(
        train_return=jnp.where(s.episodes > 0, s.episode_return / jnp.maximum(s.episodes, 1.0), jnp.nan),
        train_episodes=s.episodes,
        train_success_rate=jnp.where(s.episodes > 0, s.successes / jnp.maximum(s.episodes, 1.0), jnp.nan),
        value_scale=state.reward_scale / jnp.maximum(1.0 - state.hparams.gamma, VALUE_SCALE_FLOOR),
        agent=agent_report(p.agent, state.agent, means),
        eval=evaluation,
        physics_overflow=s.physics_overflow,
    )


def _end_of_chunk(p: _Parts, state: RunnerState) -> tuple[RunnerState, ChunkMetrics]:
    """The chunk's metrics (in lockstep: of the weights it started with), and the state for the next chunk."""
    if p.lockstep:
        metrics = _chunk_metrics(p, state, _lockstep_metrics(p, state))
        return state.replace(evaluation=_start_evaluation(p, state)), metrics  # these weights are evaluated next
    return state, _chunk_metrics(p, state, _finish(p, state))


def _run_chunk(p: _Parts, state: RunnerState, chunk_index) -> tuple[RunnerState, ChunkMetrics]:
    """Train one chunk; its ``eval`` is of the weights it started with (see align_chunks)."""
    c = p.config
    per_chunk = _steps_per_chunk(c)
    first_step = jnp.asarray(chunk_index, jnp.int32) * per_chunk
    steps = first_step + jnp.arange(per_chunk, dtype=jnp.int32)
    state = state.replace(stats=run_state.zero_stats(state.stats.agent))
    if not p.lockstep:
        evaluation = _finish(p, state)
    state, _ = jax.lax.scan(functools.partial(_env_step, p), state, steps, unroll=c.scan_unroll)
    if p.lockstep:
        return _end_of_chunk(p, state)
    return state, _chunk_metrics(p, state, evaluation)


def _update(p: _Parts, state: RunnerState, key, num_inserted) -> RunnerState:
    agent_state, _, _ = _learn(p, state.agent, state.buffer, key, state.hparams, num_inserted)
    return state.replace(agent=agent_state)


def _train(p: _Parts, key, hparams: Optional[config_lib.HParams] = None):
    """The whole run as one scan over every step; each chunk's end evaluates under a cond.

    One flat loop rather than a loop of chunks around a loop of steps keeps the
    program's loop nest as shallow as run_chunk's.
    """
    c = p.config
    state = _init(p, key, hparams)
    template = jax.eval_shape(lambda st: _chunk_metrics(p, st, _finish(p, st)), state)
    table = jax.tree.map(lambda t: jnp.zeros((p.num_chunks,) + t.shape, t.dtype), template)

    per_chunk = _steps_per_chunk(c)

    def evaluate_chunk(args):
        carry, rows, step = args
        carry, metrics = _end_of_chunk(p, carry)  # in lockstep: realigned below
        index = step // per_chunk
        rows = jax.tree.map(lambda r, m: jax.lax.dynamic_update_index_in_dim(r, m, index, 0), rows, metrics)
        return carry.replace(stats=run_state.zero_stats(carry.stats.agent)), rows, step

    def body(carry, step):
        state, rows = carry
        state, _ = _env_step(p, state, step)
        chunk_end = (step + 1) % per_chunk == 0
        state, rows, _ = jax.lax.cond(chunk_end, evaluate_chunk, lambda args: args, (state, rows, step))
        return (state, rows), None

    steps = jnp.arange(c.total_steps // c.num_envs, dtype=jnp.int32)
    (state, table), _ = jax.lax.scan(body, (state, table), steps, unroll=c.scan_unroll)
    if p.lockstep:
        final = _finish(p, state)
        evals = jax.tree.map(lambda rows, last: jnp.concatenate([rows[1:], last[None]], axis=0), table.eval, final)
        table = table._replace(eval=evals)
    return state.agent, table


def make_train(config: config_lib.TrainConfig) -> TrainProgram:
    """Build the training program for ``config`` (validated here; errors are BadInput).

    It changes nothing in the process; on a CPU that ``aac_jax.configure_cpu()`` has not set up it
    warns once (docs/cpu-backend.md)."""
    cpu_backend.warn_unconfigured()
    config_lib.validate(config)
    env = make_env(config)
    if config.buffer_size // config.num_envs <= env.max_steps:
        raise BadInput(
            f"buffer_size ({config.buffer_size}) over num_envs ({config.num_envs}) must exceed the env's episode "
            f"limit ({env.max_steps}): each env keeps its own ring of buffer_size / num_envs transitions"
        )
    agent = make_agent(config, env.action_size)
    if not type(agent).__module__.startswith("aac_jax."):  # a plug-in's: its contract, before anything compiles
        from aac_jax.agents import contract

        contract.check(
            agent, config.algo, obs_lib.input_size(env), env.action_size, config.batch_size,
            config_lib.traced_hparams(config),
        )  # fmt: skip
    p = _Parts(
        config=config,
        env=env,
        agent=agent,
        lockstep=config_lib.lockstep_evaluation(config),
        num_chunks=config.total_steps // config.eval_interval,
        default_hparams=config_lib.traced_hparams(config),
    )
    functions = [functools.partial(f, p) for f in (_train, _init, _run_chunk, _update, _finish)]
    if config.matmul_precision in ("float32", "tensorfloat32"):
        functions = [_with_precision(f, config.matmul_precision) for f in functions]
    # TrainProgram's first five fields, in order
    return TrainProgram(*functions, config=config, env=env, agent=p.agent, num_chunks=p.num_chunks)


def _with_precision(fn, precision: str):
    """``fn`` traced under ``jax.default_matmul_precision(precision)``, which sets every dot it traces."""

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with jax.default_matmul_precision(precision):
            return fn(*args, **kwargs)

    return wrapped
