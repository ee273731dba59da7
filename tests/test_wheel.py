"""The built wheel installs into a fresh venv and runs: ``aac-jax envs`` and a tiny ``train``,
from outside the repository, with the wheel's own package (its envs and their XML files).

The fresh venv borrows the test venv's installed dependencies through a ``.pth`` line (no
network); a ``.pth`` inside a borrowed folder is not read, so the repository's editable install
stays out, and ``aac_jax`` comes from the wheel.
"""

import os
import site
import subprocess
import sys
import venv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_wheel_installs_into_a_fresh_venv_and_trains(tmp_path, tiny_args):
    wheels = tmp_path / "wheels"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", ROOT, "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stderr[-3000:]
    assert "deprecat" not in (build.stdout + build.stderr).lower()  # the license metadata among them
    (wheel,) = wheels.glob("aac_jax-*.whl")
    env = tmp_path / "venv"
    venv.create(env, with_pip=False)  # this pip installs into it (--python): no ensurepip
    python = env / "bin" / "python"
    target = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True
    ).stdout.strip()
    with open(os.path.join(target, "borrowed_dependencies.pth"), "w") as f:
        f.write("\n".join(site.getsitepackages()) + "\n")
    install = subprocess.run(
        [str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
        capture_output=True,
        text=True,
    )
    assert install.returncode == 0, install.stderr[-3000:]
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = subprocess.run(
        [str(python), "-c", "import aac_jax, aac_jax.envs; print(aac_jax.__file__); print(aac_jax.envs.__file__)"],
        capture_output=True,
        text=True,
        cwd=work,
    )
    assert where.returncode == 0, where.stderr[-3000:]
    assert all(line.startswith(target) for line in where.stdout.split()), where.stdout  # the wheel's, not the repo's
    cli = str(env / "bin" / "aac-jax")
    envs = subprocess.run([cli, "envs"], capture_output=True, text=True, cwd=work, timeout=120)
    assert envs.returncode == 0 and all(n in envs.stdout for n in ("mass_spring_damper", "robot_arm", "quadcopter"))
    # the arguments of conftest's trained_run: the program the persistent compilation cache holds
    # by now (its key leaves out source locations, so the wheel's copy of the code hits it)
    args = ["--env", "mass_spring_damper", "--her", "future", "--train-adviser", "1.3,0.01,0.01", "--eval-adviser", "1,0,0",
            "--eval-adviser", "1.3,0.1,0.1", "--seeds", "2"]  # fmt: skip
    train = subprocess.run(
        [cli, "train", *args, "--out", "run", *tiny_args],
        capture_output=True,
        text=True,
        cwd=work,
        timeout=300,
    )
    assert train.returncode == 0, train.stderr[-3000:]
    assert (work / "run" / "metrics.json").is_file() and (work / "run" / "config.json").is_file()
