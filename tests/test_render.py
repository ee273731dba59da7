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
