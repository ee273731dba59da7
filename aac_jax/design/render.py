"""Videos of rollouts for people: MuJoCo's offscreen renderer, or a matplotlib animation.

``render(env, policy, out_path, ...)`` rolls out one fixed evaluation episode
(deterministic policy, with an optional adviser) and writes a GIF (or an MP4
where ffmpeg exists).  It tries MuJoCo's renderer (headless needs ``MUJOCO_GL=egl`` or
``osmesa`` set before MuJoCo is first imported; ``aac-jax render`` sets egl) and falls back to a matplotlib drawing of
the achieved goal, the real goal and the adviser's fake goal when no GL works.
It returns which backend was used.
"""

from __future__ import annotations

import shutil
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.core import evaluate as eval_lib
from aac_jax.errors import BadInput


def _qpos(data):
    """The MuJoCo joint state a frame draws: the env's own, a wrapped one's, or (an env whose state is
    not MuJoCo's) none, which the plot backend does without."""
    for holder in (data, getattr(data, "data", None)):
        if hasattr(holder, "qpos"):
            return holder.qpos
    state = getattr(data, "state", None)  # Fetch on MuJoCo Warp carries MuJoCo's state as a dict
    if isinstance(state, dict) and "qpos" in state:
        return state["qpos"]
    return jnp.zeros((0,), jnp.float32)


def rollout(env, policy: Callable, adviser, episode: int, steps: int, key=None):
    """qpos, achieved goals, desired goals and fake goals (g_a - eps) of one evaluation episode.

    ``policy(x, key) -> action`` gets the actor's extended observation and a fresh key.
    """
    keys = jax.random.split(jax.random.PRNGKey(0) if key is None else key, steps)

    def act(state, k):
        return policy(eval_lib.policy_input(state), k)

    def shown(state, k, nxt):
        return (
            _qpos(state.data),
            state.obs.achieved_goal,
            state.obs.desired_goal,
            state.obs.achieved_goal - state.synthetic_error,
        )

    run = jax.jit(lambda ks: eval_lib.run_steps(env, act, adviser, env.eval_reset(episode, adviser), shown, xs=ks)[1])
    return tuple(np.asarray(x) for x in run(keys))


def _save(frames: list, out_path: str, fps: int) -> None:
    from PIL import Image

    from aac_jax.files import FILE_SIGNATURE

    if out_path.endswith(".mp4"):
        if shutil.which("ffmpeg") is None:
            raise BadInput("writing MP4 needs ffmpeg on PATH; ask for a .gif instead")
        import subprocess

        import matplotlib.animation as animation  # noqa: F401  (ffmpeg writer through matplotlib)

        h, w, _ = frames[0].shape
        proc = subprocess.run(
            [
                "ffmpeg",
                "-y",
                "-loglevel",
                "error",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
                f"{w}x{h}",
                "-r",
                str(fps),
                "-i",
                "-",
                "-pix_fmt",
                "yuv420p",
                "-metadata",
                f"comment={FILE_SIGNATURE}",
                out_path,
            ],
            input=b"".join(f.tobytes() for f in frames),
        )
        if proc.returncode != 0:
            raise BadInput("ffmpeg failed to write the MP4")
        return
    images = [Image.fromarray(f) for f in frames]
    images[0].save(
        out_path,
        save_all=True,
        append_images=images[1:],
        duration=int(1000 / fps),
        loop=0,
        comment=FILE_SIGNATURE.encode(),
    )


def _mujoco_frames(env, qpos, desired, fake, width, height, stride):
    import copy

    import mujoco

    model = copy.deepcopy(env.mj_model)  # the goal markers move; the env's model stays as it is
    markers = {}
    for name, goals in (("goal", desired), ("fake_goal", fake)):
        try:
            markers[model.site(name).id] = goals
        except KeyError:
            pass
    renderer = mujoco.Renderer(model, height, width)
    data = mujoco.MjData(model)
    frames = []
    try:
        for i in range(0, len(qpos), stride):
            data.qpos[:] = qpos[i]
            for site, goals in markers.items():
                where = env.goal_marker(goals[i])
                if where is not None:
                    model.site_pos[site] = where
            mujoco.mj_forward(model, data)
            renderer.update_scene(data)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames


def _matplotlib_frames(env, achieved, desired, fake, width, height, stride):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dpi = 100
    fig, (ax_xy, ax_err) = plt.subplots(1, 2, figsize=(width / dpi, height / dpi), dpi=dpi)
    t = np.arange(len(achieved)) * env.dt
    error = np.linalg.norm(achieved - desired, axis=-1)
    lo = np.minimum.reduce([achieved[:, :2].min(0), desired[:, :2].min(0), fake[:, :2].min(0)]) - 0.2
    hi = np.maximum.reduce([achieved[:, :2].max(0), desired[:, :2].max(0), fake[:, :2].max(0)]) + 0.2
    frames = []
    for i in range(0, len(achieved), stride):
        ax_xy.cla()
        ax_err.cla()
        ax_xy.plot(achieved[: i + 1, 0], achieved[: i + 1, 1], color="tab:blue", label="achieved")
        ax_xy.scatter(*desired[i, :2], color="tab:green", marker="*", s=120, label="goal")
        ax_xy.scatter(*fake[i, :2], color="tab:orange", marker="x", s=60, label="fake goal")
        ax_xy.set_xlim(lo[0], hi[0])
        ax_xy.set_ylim(lo[1], hi[1])
        ax_xy.set_title(f"{env.name}: goal dims 1-2")
        ax_xy.legend(fontsize=7, loc="upper left")
        ax_err.semilogy(t[: i + 1], np.maximum(error[: i + 1], 1e-6), color="tab:red")
        ax_err.set_xlim(0, t[-1])
        ax_err.set_xlabel("time (s)")
        ax_err.set_title("|g_a - g_d|")
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return frames


def render(
    env,
    policy: Callable,
    out_path: str,
    adviser=None,
    episode: int = 0,
    steps: Optional[int] = None,
    width: int = 480,
    height: int = 360,
    fps: int = 20,
    backend: str = "auto",
) -> str:
    """Write a video of evaluation episode ``episode``; returns the backend used ("mujoco" or "matplotlib")."""
    if not (out_path.endswith(".gif") or out_path.endswith(".mp4")):
        raise BadInput(f"output must end in .gif or .mp4, got {out_path!r}")
    if not 0 <= episode < env.num_eval_episodes:
        raise BadInput(f"episode must be in [0, {env.num_eval_episodes}), got {episode}")
    steps = steps or min(env.max_steps, 300)
    qpos, achieved, desired, fake = rollout(env, policy, adviser, episode, steps)
    stride = max(1, int(round(1.0 / (fps * env.dt))))
    frames, used = None, None
    drawable = hasattr(env, "mj_model") and qpos.shape[-1] > 0
    if backend == "mujoco" and not drawable:
        raise BadInput(f"{env.name} has no MuJoCo scene to draw (its state is not MuJoCo's); use --backend matplotlib")
    if backend in ("auto", "mujoco") and drawable:
        try:
            frames, used = _mujoco_frames(env, qpos, desired, fake, width, height, stride), "mujoco"
        except Exception as err:  # no GL context on this machine
            if backend == "mujoco":
                raise BadInput(f"MuJoCo rendering failed ({err}); try --backend matplotlib") from None
    if frames is None:
        frames, used = _matplotlib_frames(env, achieved, desired, fake, width, height, stride), "matplotlib"
    from aac_jax.files import write_file

    write_file(out_path, lambda tmp: _save(frames, tmp, fps))
    return used
