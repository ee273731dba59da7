"""aac_jax.outside.policies: the authors' checkpoints against torch running their own architecture,
Stable-Baselines3 zips against SB3's predict, our runs by cell, and one-line refusals."""

import glob
import os

import numpy as np
import pytest
import torch

from aac_jax.errors import BadInput
from aac_jax.outside import policies

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHECKPOINTS = sorted(glob.glob(os.path.join(ROOT, "examples", "authors_policies", "*.pt")))


def torch_reference(path, obs):
    """The authors' actor as torch runs it: Linear-ReLU x3, Linear-Tanh, on normalised inputs."""
    data = torch.load(path, map_location="cpu", weights_only=False)  # the committed files, trusted here
    args = vars(data["args"])
    sizes = [data["actor"][f"net.{i}.weight"].shape for i in (0, 2, 4, 6)]
    net = torch.nn.Sequential(
        torch.nn.Linear(sizes[0][1], sizes[0][0]),
        torch.nn.ReLU(),
        torch.nn.Linear(sizes[1][1], sizes[1][0]),
        torch.nn.ReLU(),
        torch.nn.Linear(sizes[2][1], sizes[2][0]),
        torch.nn.ReLU(),
        torch.nn.Linear(sizes[3][1], sizes[3][0]),
        torch.nn.Tanh(),
    )
    net.load_state_dict({k.removeprefix("net."): v for k, v in data["actor"].items()})

    def norm(v, mean, std):
        v = np.clip(v, -args["clip_obs"], args["clip_obs"])
        return np.clip((v - mean) / (std + 1e-8), -args["clip_range"], args["clip_range"])

    s = norm(obs["observation"].astype(np.float32), data["s_mean"], data["s_std"])
    g = norm(obs["desired_goal"].astype(np.float32), data["g_mean"], data["g_std"])
    with torch.no_grad():
        return float(args["max_action"]) * net(torch.as_tensor(np.concatenate([s, g]), dtype=torch.float32)).numpy()


@pytest.mark.parametrize("path", CHECKPOINTS, ids=[os.path.basename(p) for p in CHECKPOINTS])
def test_the_authors_actors_act_as_torch_runs_them(path):
    policy = policies.load_policy(path)
    info = policy.info
    assert info["critic"] == "pqe" and info["seed"] == 100 and os.path.basename(path).startswith(info["env_name"])
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs = {
            "observation": rng.normal(size=info["dim_state"]) * 2,
            "achieved_goal": rng.normal(size=info["dim_goal"]),
            "desired_goal": rng.normal(size=info["dim_goal"]) * 3,  # some inputs clipped by the normaliser
        }
        action = policy(obs)
        assert action.shape == (info["dim_action"],) and action.dtype == np.float32
        np.testing.assert_allclose(action, torch_reference(path, obs), atol=2e-5)


def test_four_of_the_authors_checkpoints_are_committed_with_their_licence():
    names = {os.path.basename(p).split("_")[0] for p in CHECKPOINTS}
    assert {"FetchReach", "FetchPush", "FetchPick", "HandManipulateBlockRotateXYZ"} <= names
    folder = os.path.join(ROOT, "examples", "authors_policies")
    assert "MIT License" in open(os.path.join(folder, "LICENSE")).read()
    assert "1f5048b5ff3a769ce406565a8d61ba78bda83387" in open(os.path.join(folder, "README.md")).read()


def test_sb3_zips_act_as_sb3_predicts(experiment):

    from stable_baselines3 import SAC

    compat_advised = experiment("compat_advised")
    path = os.path.join(ROOT, "results", "compat", "sb3_mass_spring_damper.zip")
    policy = policies.load_policy(path)  # a SAC+HER model, loaded without its env
    model = SAC.load(path, env=compat_advised.make_env("mass_spring_damper"), device="cpu")
    space = model.observation_space
    rng = np.random.default_rng(1)
    for _ in range(5):
        obs = {k: rng.uniform(-1, 1, size=s.shape).astype(np.float32) for k, s in space.spaces.items()}
        np.testing.assert_allclose(policy(obs), model.predict(obs, deterministic=True)[0], atol=1e-6)


def test_our_runs_load_by_cell(smoke_run):
    out_dir, _ = smoke_run
    policy = policies.load_policy(f"{out_dir / 'mass_spring_damper'}:3")
    assert "'seed': 2" in policy.label  # cells: (her, train adviser, seed) in the sweep's order
    env = policy.program.env
    obs = {
        "observation": np.zeros(env.observation_size),
        "achieved_goal": np.zeros(env.goal_size),
        "desired_goal": np.ones(env.goal_size),
    }
    action = policy(obs)
    assert action.shape == (env.action_size,) and np.all(np.abs(action) <= 1)


def test_what_is_not_a_policy_is_refused_in_one_line(tmp_path):
    # random bytes, a truncated pickle and an empty file: torch's errors for the last two have
    # no message at all (EOFError), which once broke the one-line report
    junk = tmp_path / "junk.pt"
    for content in (bytes(range(7, 71)), b"\x80\x02}q\x00(X", b""):
        junk.write_bytes(content)
        with pytest.raises(BadInput, match="not a checkpoint of the authors' actors: .+"):
            policies.load_policy(str(junk))
    partial = tmp_path / "partial.pt"
    torch.save({"actor": {}}, partial)
    with pytest.raises(BadInput, match="no args, s_mean"):
        policies.load_policy(str(partial))
    with pytest.raises(BadInput, match="no policy at"):
        policies.load_policy(str(tmp_path / "missing.pt"))
    with pytest.raises(BadInput, match="a run's cell is a number"):
        policies.load_policy(f"{tmp_path}:x")
