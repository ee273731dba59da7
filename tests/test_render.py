"""aac-jax render, as a real subprocess, on a real run directory."""

from PIL import Image


def frames_of(path):
    with Image.open(path) as im:
        return im.n_frames, im.size


def test_render_trained_run_with_mujoco(trained_run, cli, tmp_path):
    run_dir, _ = trained_run
    out = tmp_path / "rollout.gif"
    proc = cli("render", "--run", str(run_dir), "--eval-adviser", "1.3,0.1,0.1", "--steps", "40", "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "rendered with" in proc.stdout
    n, size = frames_of(out)
    assert n == 40 and size == (480, 360)


def test_render_matplotlib_fallback_for_every_env(cli, cli_in_process, tmp_path):
    for name in ("mass_spring_damper", "robot_arm", "quadcopter"):
        out = tmp_path / f"{name}.gif"
        run = cli if name == "mass_spring_damper" else cli_in_process  # one real process is enough
        proc = run("render", "--env", name, "--backend", "matplotlib", "--steps", "20", "--out", str(out))
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert "rendered with matplotlib" in proc.stdout
        assert frames_of(out)[0] >= 10


def test_render_bad_input(cli, cli_in_process, tmp_path, trained_run):
    run_dir, _ = trained_run
    # refused before any rendering: checked in process, and the first through a real process
    for i, (args, message) in enumerate(
        (
            (["--env", "mass_spring_damper", "--out", str(tmp_path / "x.avi")], ".gif or .mp4"),
            (["--env", "mass_spring_damper", "--cell", "2", "--out", str(tmp_path / "x.gif")], "without --run"),
            (["--env", "mass_spring_damper", "--cell", "-1", "--out", str(tmp_path / "x.gif")], "--cell must be in"),
            (["--out", str(tmp_path / "x.gif")], "--run RUN_DIR or --env NAME"),
            (["--run", str(tmp_path / "nope"), "--out", str(tmp_path / "x.gif")], "does not exist"),
            (["--run", str(run_dir), "--cell", "5", "--out", str(tmp_path / "x.gif")], "--cell must be in"),
            (["--env", "robot_arm", "--episode", "10", "--out", str(tmp_path / "x.gif")], "episode"),
        )
    ):
        proc = (cli if i == 0 else cli_in_process)("render", *args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.gif").exists()


def test_render_an_env_without_mujoco_state(cli_in_process, tmp_path):
    """A plug-in env whose state is no MuJoCo data renders with the plot backend (auto picks it), and
    --backend mujoco is refused in one line, instead of a traceback."""
    plugin = tmp_path / "plain_state_plugin.py"
    plugin.write_text(
        "import jax.numpy as jnp\n"
        "from aac_jax import envs\n"
        "from aac_jax.envs.mass_spring_damper import MassSpringDamper, MassSpringDamperConfig\n"
        "class PlainSpring(MassSpringDamper):\n"
        "    name = 'plain_spring'\n"
        "    def _sample_initial(self, key):\n"
        "        data, goal = super()._sample_initial(key)\n"
        "        return (data.qpos, data.qvel), goal\n"
        "    def _eval_initial(self, index):\n"
        "        data, goal = super()._eval_initial(index)\n"
        "        return (data.qpos, data.qvel), goal\n"
        "    def _physics_step(self, data, action):\n"
        "        d = super()._physics_step(self._wrap(data), action)\n"
        "        return (d.qpos, d.qvel)\n"
        "    def _observe(self, data):\n"
        "        return super()._observe(self._wrap(data))\n"
        "    def _wrap(self, data):\n"
        "        from aac_jax.envs.joints import JointState\n"
        "        return JointState(qpos=data[0], qvel=data[1])\n"
        "envs.register('plain_spring', PlainSpring, MassSpringDamperConfig, replace=True)\n"
    )
    out = tmp_path / "plain.gif"
    args = ["--plugin", str(plugin), "--env", "plain_spring", "--steps", "12"]
    done = cli_in_process("render", *args, "--out", str(out))
    assert done.returncode == 0 and "rendered with matplotlib" in done.stdout, done.stderr[-2000:]
    refused = cli_in_process("render", *args, "--backend", "mujoco", "--out", str(tmp_path / "m.gif"))
    assert refused.returncode == 2 and "has no MuJoCo scene to draw" in refused.stderr
    assert "Traceback" not in refused.stderr and not (tmp_path / "m.gif").exists()
