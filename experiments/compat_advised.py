"""AAC in front of policies trained by another library: Stable-Baselines3 SAC+HER policies, on our
Gymnasium adapter and on a third-party goal env, evaluated with and without an adviser.

For each env it trains (or, with ``--reuse``, loads) an SB3 SAC+HER policy, then runs it on fixed
episodes (reset seeds ``0 .. episodes-1``) for a fixed horizon, bare and behind
``aac_jax.envs.gymnasium.Advised`` with PID (1.3, 0.1, 0.1), and reports the steady-state error:
the mean of ``|achieved_goal - real goal|`` over the last ``window`` steps.

* ``mass_spring_damper`` through our adapter (``aac_jax.envs.gymnasium.make``).  For the
  evaluation its success thresholds are set out of reach so every episode runs the whole horizon
  (the policy's inputs do not depend on them).
* ``PointMaze_Open-v3`` from Gymnasium-Robotics, ``continuing_task=True, reset_target=False``:
  the episode goes on at the goal, so the policy has to hold it.  Gymnasium-Robotics'
  ``FetchReach`` does not run with MuJoCo 4.0.1 (its ``set_joint_qpos`` asserts
  ``model.jnt_type[i] in (mjJNT_HINGE, mjJNT_SLIDE)``, and MuJoCo 4's ``mjJNT_HINGE == np.int32(3)``
  is False), so this is the third-party goal env here.

Writes ``results/compat/compat.json``, ``results/compat/COMPAT.md`` and the two policies
(``sb3_<env>.zip``, small) that ``tests/test_gymnasium.py`` evaluates again.

    python experiments/compat_advised.py            # train both (about 10 min on 2 CPU cores)
    python experiments/compat_advised.py --reuse    # evaluate the saved policies only
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
import warnings

import numpy as np

from aac_jax.cli import parse_script, script_error
from aac_jax.files import write_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "results", "compat")
ADVISER = (1.3, 0.1, 0.1)


def make_env(name: str, evaluation: bool = False):
    """The Gymnasium goal env of ``name``: ours through the adapter, or Gymnasium-Robotics' point maze."""
    if name == "mass_spring_damper":
        from aac_jax.envs import gymnasium as gym_adapter

        if evaluation:  # thresholds out of reach: a fixed horizon, whatever the policy does
            return gym_adapter.make(name, max_steps=400, success_position=1e-9, success_velocity=1e-9)
        return gym_adapter.make(name, max_steps=200)
    if name == "PointMaze_Open-v3":
        import gymnasium
        import gymnasium_robotics

        gymnasium.register_envs(gymnasium_robotics)
        return gymnasium.make(
            name, continuing_task=True, reset_target=False, max_episode_steps=400 if evaluation else 300
        )
    raise ValueError(f"unknown env {name!r}")


def control_dt(name: str, env) -> float:
    """The env's control step (PointMaze keeps it on its inner point env)."""
    if name == "PointMaze_Open-v3":
        return float(env.unwrapped.point_env.dt)
    return float(env.unwrapped.dt)


def her_sac(env, seed: int, learning_starts: int = 1000, batch_size: int = 256, width: int = 64, gamma: float = 0.99):
    """SB3's SAC with HER (4 future goals per transition) on a Gymnasium goal env, two hidden
    layers of ``width``: how this comparison trains, and the test suite's SB3 check builds it."""
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.logger import Logger

    her = dict(n_sampled_goal=4, goal_selection_strategy="future", copy_info_dict=True)
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs=her,
                learning_starts=learning_starts, batch_size=batch_size, gamma=gamma,
                policy_kwargs=dict(net_arch=[width, width]), seed=seed, verbose=0)  # fmt: skip
    # SB3's default logger makes an empty SB3-<time> folder in the temp dir on every learn()
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def train(name: str, steps: int, seed: int, path: str):
    model = her_sac(make_env(name), seed, gamma=0.98 if name != "mass_spring_damper" else 0.99)
    model.learn(total_timesteps=steps, progress_bar=False)
    model.save(path)
    return model


def steady_state_errors(model, name: str, adviser, episodes: int, horizon: int, window: int) -> np.ndarray:
    """Per fixed episode: mean ``|achieved - real goal|`` over the last ``window`` of ``horizon`` steps."""
    from aac_jax.envs import gymnasium as gym_adapter

    env = make_env(name, evaluation=True)
    if adviser is not None:
        env = gym_adapter.Advised(env, adviser, dt=control_dt(name, env))
    errors = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        trace = []
        for _ in range(horizon):
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            goal = env.real_goal if adviser is not None else obs["desired_goal"]
            trace.append(float(np.linalg.norm(obs["achieved_goal"] - goal)))
            if terminated or truncated:
                break
        errors.append(np.mean(trace[-window:]))
    return np.asarray(errors)


def evaluate(model, name: str, episodes: int, horizon: int, window: int) -> dict:
    bare = steady_state_errors(model, name, None, episodes, horizon, window)
    advised = steady_state_errors(model, name, ADVISER, episodes, horizon, window)
    return {"none": bare.tolist(), "PID(1.3,0.1,0.1)": advised.tolist()}


README_BEGIN, README_END = "<!-- compat:begin -->", "<!-- compat:end -->"


def table(report: dict) -> list[str]:
    lines = [
        "| env | library | training steps | no adviser | PID(1.3, 0.1, 0.1) | reduction |",
        "|---|---|---:|---|---|---:|",
    ]
    for name, row in report["envs"].items():
        bare, advised = np.asarray(row["none"]), np.asarray(row["PID(1.3,0.1,0.1)"])
        lines.append(
            f"| {name} | {row['library']} | {row['steps']} | {bare.mean():.4f} ± {bare.std():.4f} | "
            f"{advised.mean():.4f} ± {advised.std():.4f} | {1 - advised.mean() / bare.mean():+.0%} |"
        )
    return lines


def markdown(report: dict) -> str:
    lines = [
        "# SB3 policies behind an AAC adviser",
        "",
        f"Command: `{report['command']}`",
        "",
        "Stable-Baselines3 SAC+HER (64x64 nets, seed "
        f"{report['seed']}), evaluated deterministically on fixed episodes (reset seeds 0..{report['episodes'] - 1}), "
        f"{report['horizon']} steps each; steady-state error = mean |achieved - real goal| over the last "
        f"{report['window']} steps, mean ± std over episodes.",
        "",
        *table(report),
    ]
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True)
class Args:
    """SB3 SAC+HER policies on our adapter and on PointMaze, behind an adviser."""

    envs: tuple[str, ...] = ("mass_spring_damper", "PointMaze_Open-v3")
    """Envs to train and measure on."""
    steps: tuple[int, ...] = (20_000, 30_000)
    """Training steps per env (one per env)."""
    seed: int = 0
    """Training seed."""
    episodes: int = 10
    """Evaluation episodes."""
    horizon: int = 400
    """Evaluation horizon."""
    window: int = 100
    """Steady-state window."""
    reuse: bool = False
    """Load the saved policies instead of training."""
    out: str = OUT
    """Output folder."""
    readme: str = os.path.join(ROOT, "docs", "tutorials", "pretrained.md")
    """The page to put the table in ('' for none)."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if len(args.steps) != len(args.envs):
        script_error("give one --steps per env")
    from stable_baselines3 import SAC

    os.makedirs(args.out, exist_ok=True)
    report = {
        "command": "python experiments/compat_advised.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "seed": args.seed,
        "episodes": args.episodes,
        "horizon": args.horizon,
        "window": args.window,
        "envs": {},
    }
    for name, steps in zip(args.envs, args.steps):
        path = os.path.join(args.out, f"sb3_{name}.zip")
        start = time.perf_counter()
        if args.reuse:
            model = SAC.load(path, env=make_env(name))
        else:
            print(f"{name}: training SB3 SAC+HER for {steps} steps", flush=True)
            model = train(name, steps, args.seed, path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            row = evaluate(model, name, args.episodes, args.horizon, args.window)
        library = "ours, via aac_jax.envs.gymnasium" if name == "mass_spring_damper" else "Gymnasium-Robotics"
        report["envs"][name] = {"library": library, "steps": steps, "policy": os.path.basename(path), **row}
        print(
            f"{name}: no adviser {np.mean(row['none']):.4f}, PID {np.mean(row['PID(1.3,0.1,0.1)']):.4f} "
            f"({time.perf_counter() - start:.0f} s)",
            flush=True,
        )
    for file, text in (("compat.json", json.dumps(report, indent=1)), ("COMPAT.md", markdown(report))):
        path = os.path.join(args.out, file)
        write_text(path, text)
        print(f"wrote {path}")
    from aac_jax.files import replace_between

    if args.readme and replace_between(args.readme, README_BEGIN, README_END, "\n".join(table(report))):
        print(f"updated the table in {args.readme}")
    print(markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
