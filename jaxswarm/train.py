"""A-CTDE training as one scanned program: `make_train(config) -> Trainer`.

Every tick, for a batch of environments: the shared policy acts once per robot on that robot's
own input, the environments step, every attached robot's transition goes into one replay buffer,
the policy learns `updates_per_tick` times, and (method "gsp") the GSP network stores
(broadcasts, heading change) and learns once. `jax.jit(jax.vmap(trainer.train))(keys)` trains
independent seeds in one program; the CLI runs `run_chunk` repeatedly instead, to report and
checkpoint between chunks.
"""

import dataclasses
from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxswarm import evaluation, layout_replay, methods, prioritised_replay, stuck_starts
from jaxswarm.config import TrainConfig
from jaxswarm.envs import CollectiveTransport, EnvState, TeamView, batch, discrete_to_wheel_delta
from jaxswarm.learners import (
    GSPSample,
    GSPState,
    LearnerState,
    NStepWindow,
    ReplayState,
    Transition,
    make_ddpg,
    make_dqn,
    make_gsp,
    nstep_transition,
    replay_add,
    replay_init,
    replay_sample,
    replay_take,
    window_init,
    window_push,
    written_slots,
)


@struct.dataclass
class ChunkStats:
    """Sums over the ticks since the last `run_chunk` began (the driver turns them into rates)."""

    episodes: jax.Array  # () int32 episodes finished
    successes: jax.Array  # () int32 of which terminated at the goal
    reward: jax.Array  # () float32 sum of rewards of attached robots
    # () int32 ticks of attached robots: the reward sum's own count (stored transitions are
    # fewer: a failing robot's last tick, and goal ticks when store_terminal is off)
    attached_ticks: jax.Array
    loss: jax.Array  # () float32 sum of the learner's critic/TD loss over updates
    gsp_loss: jax.Array  # () float32 sum of GSP's prediction MSE (scaled label units) over updates
    updates: jax.Array  # () int32 learning iterations done


@struct.dataclass
class ChosenPolicy:
    """The greedy policy that scored best so far on the selection layouts (config.select_every):
    what the run reports instead of its last iterate."""

    params: chex.ArrayTree  # the learner's acting params (or their Polyak average)
    gsp_params: chex.ArrayTree  # GSP's params when method "gsp"; () otherwise
    score: jax.Array  # () float32 its success on the selection layouts (-1 before any)
    tick: jax.Array  # () int32 the tick it was scored at


@struct.dataclass
class TrainCarry:
    learner: LearnerState
    replay: ReplayState
    gsp: GSPState | jax.Array  # the GSP predictor, or a placeholder () when method != "gsp"
    env_state: EnvState  # leading (num_envs,)
    obs: jax.Array  # (num_envs, N, 31) current observations
    team: TeamView  # leading (num_envs,)
    gate_opening: jax.Array  # () metres, the curriculum's current opening
    episodes: jax.Array  # () int32 episodes finished since the start (drives the curriculum)
    tick: jax.Array  # () int32 ticks done
    key: jax.Array
    stats: ChunkStats
    # the last n_step ticks of one-step transitions; None (no leaves) when n_step is 1, so
    # that one-step checkpoints keep their layout
    window: NStepWindow | None = None
    # a Polyak average of the learner's params, which the greedy policy acts with; None when
    # policy_ema_tau is None
    policy_ema: chex.ArrayTree | None = None
    # the best-scoring greedy policy so far; None when select_every is 0
    chosen: ChosenPolicy | None = None
    # the start keys of the current episodes and of those that timed out; None when
    # layout_replay is 0
    layouts: layout_replay.LayoutReplay | None = None
    # the states that earlier episodes were truncated in; None when stuck_starts is 0
    stuck: stuck_starts.StuckStarts | None = None
    # each replay slot's priority; None when replay_priority is 0 (uniform draws)
    priorities: prioritised_replay.Priorities | None = None


def _zero_stats():
    zero_i, zero_f = jnp.zeros((), jnp.int32), jnp.zeros((), jnp.float32)
    return ChunkStats(zero_i, zero_i, zero_f, zero_i, zero_f, zero_f, zero_i)


class Trainer(NamedTuple):
    init: callable  # key -> TrainCarry
    run_chunk: callable  # (carry, num_ticks static) -> carry with fresh stats summed over it
    train: callable  # key -> TrainCarry after config.total_ticks
    # carry -> evaluation.Policy (greedy, for any environment of the config): the chosen
    # policy when the run keeps one, else the last iterate (or its Polyak average)
    policy: callable
    # carry -> the carry that `policy` acts with, its chosen or averaged params swapped in and
    # `chosen` and `policy_ema` set to None: every carry of a run then has one structure, so
    # one compiled `score` serves the chosen policy and the live one
    acting: callable
    # (carry, keys (E,), count=None) -> evaluation.Outcome of the greedy policy on those layouts
    score: callable
    # carry -> (carry, score ()): scores the current greedy policy on the selection layouts
    # and keeps it as `carry.chosen` when it scores at least as well as the one kept
    # (select_every > 0); `keep` is its second half, for a caller that scores by itself
    select: callable
    keep: callable  # (carry, score ()) -> carry
    selection_keys: jax.Array  # (config.select_layouts,) the layouts `select` scores on
    # carry -> evaluation.StochasticPolicy: acting as in training, with exploration noise
    exploring_policy: callable
    env: CollectiveTransport
    config: TrainConfig


def learner_hyperparameters(config: TrainConfig):
    """The chosen algorithm's config as the learner gets it: with `lr_anneal_steps` set to the
    run's updates where it anneals (the learner's own `lr_anneal`, else the run's)."""
    hyper = config.learner
    anneal = config.lr_anneal if hyper.lr_anneal is None else hyper.lr_anneal
    if anneal:
        updates = (config.total_ticks - config.learning_starts) * config.updates_per_tick
        hyper = dataclasses.replace(hyper, lr_anneal_steps=max(updates, 1))
    return hyper


def make_learner(config: TrainConfig, obs_dim: int):
    hyper = learner_hyperparameters(config)
    if config.discrete:
        return make_dqn(hyper, obs_dim)
    return make_ddpg(hyper, obs_dim, 2, config.env.max_wheel_delta)


def make_train(config: TrainConfig) -> Trainer:
    env = CollectiveTransport(config.num_robots, config.obstacles)
    env_params = env.check_params(config.env)
    num_envs, num_robots = config.num_envs, config.num_robots
    num_actors = num_envs * num_robots
    obs_dim = methods.input_dim(config.method, num_robots)
    learner = make_learner(config, obs_dim)
    use_gsp = config.method == "gsp"
    gsp = make_gsp(config.gsp, num_robots) if use_gsp else None
    batch_size = config.learner.batch_size
    curriculum = config.obstacles == "gate" and config.gate_curriculum

    def gsp_params_of(gsp_state):
        return gsp_state.params if use_gsp else jnp.zeros(())

    def gsp_prediction(gsp_state, broadcast):
        """(E, N) broadcasts -> (E,) deterministic predictions (zeros unless method "gsp")."""
        if not use_gsp:
            return jnp.zeros(broadcast.shape[:-1])
        return gsp.predict(gsp_state, broadcast)

    def inputs(obs, team, prediction):
        """(E, N, 31), (E,) -> (E, N, D) policy inputs, one place for every method."""
        return jax.vmap(lambda o, t, p: methods.policy_input(config.method, o, t, p))(
            obs, team, prediction
        )

    def wheel_delta(action):
        if config.discrete:
            return discrete_to_wheel_delta(action, env_params.max_wheel_delta)
        return action

    def opening(episodes):
        if not curriculum:
            return jnp.asarray(env_params.gate_opening, jnp.float32)
        shrunk = config.gate_start_opening - config.gate_shrink * (episodes // config.gate_every)
        return jnp.maximum(shrunk, env_params.gate_opening).astype(jnp.float32)

    def init(key) -> TrainCarry:
        key, key_learner, key_gsp, key_env = jax.random.split(key, 4)
        learner_state = learner.init(key_learner, jnp.zeros((obs_dim,)), num_actors)
        action_example = (
            jnp.zeros((), jnp.int32) if config.discrete else jnp.zeros((2,), jnp.float32)
        )
        example = Transition(
            obs=jnp.zeros((obs_dim,)),
            action=action_example,
            reward=jnp.zeros(()),
            next_obs=jnp.zeros((obs_dim,)),
            terminated=jnp.zeros((), bool),
            num_steps=jnp.ones((), jnp.int32),
        )
        gate_opening = opening(jnp.zeros((), jnp.int32))
        params = env_params.replace(gate_opening=gate_opening)
        episode_keys = jax.random.split(key_env, num_envs)
        obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(episode_keys, params)
        team = jax.vmap(env.team_view, in_axes=(0, None))(env_state, params)
        window = None
        if config.n_step > 1:
            window = window_init(
                jax.tree.map(lambda x: jnp.stack([x] * num_actors), example), config.n_step
            )
        gsp_state = gsp.init(key_gsp, num_envs) if use_gsp else jnp.zeros(())
        return TrainCarry(
            learner=learner_state,
            replay=replay_init(example, config.learner.buffer_size),
            gsp=gsp_state,
            env_state=env_state,
            obs=obs,
            team=team,
            gate_opening=gate_opening,
            episodes=jnp.zeros((), jnp.int32),
            tick=jnp.zeros((), jnp.int32),
            key=key,
            stats=_zero_stats(),
            window=window,
            layouts=layout_replay.init(episode_keys, config.layout_replay_size)
            if config.layout_replay
            else None,
            priorities=prioritised_replay.init(config.learner.buffer_size)
            if config.replay_priority
            else None,
            stuck=stuck_starts.init(env_state, config.stuck_starts_size)
            if config.stuck_starts
            else None,
            policy_ema=None if config.policy_ema_tau is None else learner_state.params,
            chosen=None
            if not config.select_every
            else ChosenPolicy(
                params=learner_state.params,
                gsp_params=gsp_params_of(gsp_state),
                score=jnp.full((), -1.0, jnp.float32),
                tick=jnp.zeros((), jnp.int32),
            ),
        )

    def learn(key, carry: TrainCarry):
        """`updates_per_tick` learning iterations of the policy, one of GSP."""
        # The importance weights' exponent, from replay_correction to 1 over the run.
        progress = carry.tick.astype(jnp.float32) / max(config.total_ticks, 1)
        beta = config.replay_correction + (1.0 - config.replay_correction) * progress

        def one_update(state, key):
            learner_state, priorities = state
            key_sample, key_update = jax.random.split(key)
            if config.replay_priority:
                slots, weights = prioritised_replay.draw(
                    key_sample, priorities, carry.replay.size, batch_size, beta
                )
                batch = replay_take(carry.replay, slots)
            else:
                batch = replay_sample(key_sample, carry.replay, batch_size)
            if config.mirror_augment:  # its own key, so that runs without it draw as before
                batch = methods.mirror_at_random(
                    jax.random.fold_in(key_sample, 1), batch, config.method, config.discrete
                )
            if config.replay_priority:
                learner_state, metrics = learner.update(key_update, learner_state, batch, weights)
                priorities = prioritised_replay.learned(
                    priorities, slots, metrics["td_abs"], config.replay_priority
                )
            else:
                learner_state, metrics = learner.update(key_update, learner_state, batch)
            # DQN reports "loss", DDPG/TD3 "critic_loss": the TD loss either way.
            loss = metrics["loss"] if "loss" in metrics else metrics["critic_loss"]
            return (learner_state, priorities), loss

        key_updates, key_gsp = jax.random.split(key)
        (learner_state, priorities), losses = jax.lax.scan(
            one_update,
            (carry.learner, carry.priorities),
            jax.random.split(key_updates, config.updates_per_tick),
        )
        gsp_state, gsp_loss = carry.gsp, jnp.zeros(())
        if use_gsp:
            gsp_state, gsp_metrics = gsp.update(key_gsp, carry.gsp)
            gsp_loss = gsp_metrics["prediction_mse"]
        return learner_state, priorities, gsp_state, jnp.sum(losses), gsp_loss

    def tick(carry: TrainCarry, _):
        key, key_act, key_gsp, key_reset, key_learn = jax.random.split(carry.key, 5)
        params = env_params.replace(gate_opening=carry.gate_opening)
        gsp_state = carry.gsp
        if use_gsp:  # the prediction the robots see: explored in the paper's GSP form
            prediction, gsp_state = gsp.act(key_gsp, carry.gsp, carry.team.broadcast)
        else:
            prediction = gsp_prediction(carry.gsp, carry.team.broadcast)
        x = inputs(carry.obs, carry.team, prediction)  # (E, N, D)
        action, learner_state = learner.act(
            key_act, carry.learner, x.reshape(num_actors, obs_dim), True
        )
        delta = wheel_delta(action).reshape(num_envs, num_robots, 2)
        final_obs, env_state, reward, terminated, truncated, info = jax.vmap(
            env.step_no_reset, in_axes=(0, 0, None)
        )(carry.env_state, delta, params)
        done = terminated | truncated
        ended = jnp.sum(done, dtype=jnp.int32)
        episodes = carry.episodes + ended
        # New episodes start with the curriculum's opening that counts this tick's endings.
        next_opening = opening(episodes)
        reset_params = env_params.replace(gate_opening=next_opening)
        layouts, stuck = carry.layouts, carry.stuck
        if config.layout_replay:
            key_reset, key_replay = jax.random.split(key_reset)
            layouts = layout_replay.remember(layouts, truncated & ~terminated)
            reset_keys = layout_replay.draw(
                key_replay, layouts, jax.random.split(key_reset, num_envs), config.layout_replay
            )
            layouts = layout_replay.started(layouts, done, reset_keys)
        elif config.stuck_starts:  # the states cut short now, before new episodes replace them
            key_reset, key_stuck = jax.random.split(key_reset)
            reset_keys = jax.random.split(key_reset, num_envs)
            stuck = stuck_starts.remember(carry.stuck, env_state, truncated & ~terminated)
        else:
            reset_keys = jax.random.split(key_reset, num_envs)
        # New episodes are drawn only on ticks where one ends, and only for those environments.
        obs, env_state, info = batch.auto_reset(
            env, reset_keys, done, final_obs, env_state, info, reset_params
        )
        if config.stuck_starts:
            obs, env_state, team = stuck_starts.draw(
                key_stuck,
                stuck,
                done,
                (obs, env_state, info.team),
                lambda state: env.episode_from(state, reset_params),
                config.stuck_starts,
            )
            info = info.replace(team=team)

        # The transition's next input is the state reached, before any auto-reset.
        next_prediction = gsp_prediction(carry.gsp, info.final_team.broadcast)
        next_x = inputs(info.final_obs, info.final_team, next_prediction)
        # A robot's transition is kept when it grips at both ends of the tick: a failure is
        # not the policy's doing, and a failed robot's blind observation is never acted on.
        stored = (info.attached & info.final_team.attached).reshape(num_actors)
        if not config.store_terminal:
            stored = stored & ~jnp.repeat(terminated, num_robots)
        transitions = Transition(
            obs=x.reshape(num_actors, obs_dim),
            action=action,
            reward=(reward * config.reward_scale).reshape(num_actors),
            next_obs=next_x.reshape(num_actors, obs_dim),
            terminated=jnp.repeat(terminated, num_robots),
            num_steps=jnp.ones((num_actors,), jnp.int32),
        )
        window = carry.window
        if config.n_step > 1:
            window = window_push(window, transitions, stored, jnp.repeat(done, num_robots))
            transitions, stored = nstep_transition(window, config.learner.gamma)
        priorities = carry.priorities
        if config.replay_priority:
            slots = written_slots(carry.replay, stored)
            priorities = prioritised_replay.added(priorities, slots, stored)
        replay = replay_add(carry.replay, transitions, stored)
        if use_gsp:
            # The label of the broadcasts before the step is the heading change over it.
            sample = GSPSample(
                inputs=carry.team.broadcast,
                label=jnp.clip(info.heading_change * config.gsp_label_scale, -1.0, 1.0),
                prediction=prediction,
                next_inputs=info.final_team.broadcast,
                terminated=terminated,
            )
            gsp_state = gsp.add(gsp_state, sample, jnp.ones(num_envs, bool))
        carry = carry.replace(
            learner=learner_state, replay=replay, gsp=gsp_state, priorities=priorities
        )

        def skip(key, carry):
            return carry.learner, carry.priorities, carry.gsp, jnp.zeros(()), jnp.zeros(())

        ready = (carry.tick >= config.learning_starts) & (replay.size >= batch_size)
        learner_state, priorities, gsp_state, loss, gsp_loss = jax.lax.cond(
            ready, learn, skip, key_learn, carry
        )
        learner_state = learner.reset_exploration(learner_state, jnp.repeat(done, num_robots))
        policy_ema = carry.policy_ema
        if config.policy_ema_tau is not None:
            policy_ema = optax.incremental_update(
                learner_state.params, policy_ema, config.policy_ema_tau
            )
        if use_gsp:
            gsp_state = gsp.reset_exploration(gsp_state, done)
        stats = carry.stats
        stats = ChunkStats(
            episodes=stats.episodes + ended,
            successes=stats.successes + jnp.sum(terminated, dtype=jnp.int32),
            reward=stats.reward + jnp.sum(reward * info.attached),
            attached_ticks=stats.attached_ticks + jnp.sum(info.attached, dtype=jnp.int32),
            loss=stats.loss + loss,
            gsp_loss=stats.gsp_loss + gsp_loss,
            updates=stats.updates + ready.astype(jnp.int32) * config.updates_per_tick,
        )
        carry = carry.replace(
            learner=learner_state,
            gsp=gsp_state,
            env_state=env_state,
            obs=obs,
            team=info.team,
            gate_opening=next_opening,
            episodes=episodes,
            tick=carry.tick + 1,
            key=key,
            stats=stats,
            window=window,
            policy_ema=policy_ema,
            layouts=layouts,
            stuck=stuck,
            priorities=priorities,
        )
        return carry, None

    def run_chunk(carry: TrainCarry, num_ticks: int) -> TrainCarry:
        carry = carry.replace(stats=_zero_stats())
        carry, _ = jax.lax.scan(tick, carry, None, length=num_ticks)
        return carry

    def train(key) -> TrainCarry:
        return run_chunk(init(key), config.total_ticks)

    def team_input(carry, obs, team):
        """One team's (N, D) policy inputs, with GSP's deterministic prediction."""
        prediction = gsp_prediction(carry.gsp, team.broadcast[None])[0]
        return methods.policy_input(config.method, obs, team, prediction)

    def acting_carry(carry: TrainCarry) -> TrainCarry:
        """The carry whose learner and GSP params the greedy policy acts with: the chosen ones,
        else the Polyak average's, else the last iterate's. A chosen policy that was never
        scored (a carry trained by `train` or `run_chunk` alone, without `select`) is no choice:
        the live policy acts."""
        if carry.chosen is not None:
            live = acting_carry(carry.replace(chosen=None))
            scored = carry.chosen.score >= 0
            pick = lambda chosen, own: jax.tree.map(  # noqa: E731
                lambda c, o: jnp.where(scored, c, o), chosen, own
            )
            learner_state = live.learner.replace(
                params=pick(carry.chosen.params, live.learner.params)
            )
            gsp_state = live.gsp
            if use_gsp:
                gsp_state = live.gsp.replace(params=pick(carry.chosen.gsp_params, live.gsp.params))
            return live.replace(learner=learner_state, gsp=gsp_state)
        if carry.policy_ema is not None:
            learner_state = carry.learner.replace(params=carry.policy_ema)
            return carry.replace(learner=learner_state, policy_ema=None)
        return carry

    def policy(carry: TrainCarry):
        """Greedy policy of a (single-seed) carry, as evaluation.Policy (see acting_carry)."""
        carry = acting_carry(carry)

        def act(obs, team):
            return wheel_delta(learner.policy(carry.learner, team_input(carry, obs, team)))

        return act

    def score(carry: TrainCarry, keys, count=None) -> evaluation.Outcome:
        """Greedy outcomes of the carry's policy on the layouts of `keys` (evaluation.outcomes:
        the first `count` of them)."""
        return evaluation.outcomes(env, env_params, policy(carry), keys, count=count)

    selection_keys = evaluation.layout_keys(evaluation.SELECTION, config.select_layouts)

    def select(carry: TrainCarry):
        """Scores the current greedy policy (the chosen one set aside) on the selection layouts
        and keeps it when it does at least as well as the chosen one (`keep`)."""
        success = score(carry.replace(chosen=None), selection_keys).success
        selection_score = jnp.mean(success.astype(jnp.float32))
        return keep(carry, selection_score), selection_score

    def keep(carry: TrainCarry, score) -> TrainCarry:
        """The carry with its current greedy policy as `chosen` if `score` (its success on the
        selection layouts) is at least the chosen one's: ties go to the later, more trained
        policy."""
        current = acting_carry(carry.replace(chosen=None))
        candidate = ChosenPolicy(
            params=current.learner.params,
            gsp_params=gsp_params_of(current.gsp),
            score=score,
            tick=carry.tick,
        )
        better = score >= carry.chosen.score
        chosen = jax.tree.map(lambda new, old: jnp.where(better, new, old), candidate, carry.chosen)
        return carry.replace(chosen=chosen)

    def exploring_policy(carry: TrainCarry):
        """The policy as it acted in training: epsilon-greedy or Gaussian noise at the carry's
        final exploration level. Ornstein-Uhlenbeck noise (the paper preset's DDPG/TD3) and DQN's
        held random actions start afresh every tick: their memory belongs to the training actors,
        not to this team. GSP's prediction is its deterministic one."""

        def act(key, obs, team):
            x = team_input(carry, obs, team)
            state = carry.learner.replace(
                noise=jnp.zeros((x.shape[0], carry.learner.noise.shape[-1]), jnp.float32)
            )
            action, _ = learner.act(key, state, x, True)
            return wheel_delta(action)

        return act

    return Trainer(
        init,
        run_chunk,
        train,
        policy,
        acting_carry,
        score,
        select,
        keep,
        selection_keys,
        exploring_policy,
        env,
        config,
    )


def evaluate_carry(trainer: Trainer, carry: TrainCarry, keys=None, env=None):
    """Greedy evaluation of one seed's carry on the test layouts -> EpisodeResult batch."""
    env = trainer.env if env is None else env
    params = trainer.env.check_params(trainer.config.env)
    return evaluation.evaluate(env, params, trainer.policy(carry), keys)
