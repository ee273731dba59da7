"""Every env config field is checked at envs.make time, and the error names the valid range."""

import pytest

from aac_jax import envs


@pytest.mark.parametrize(
    "name, overrides, message",
    [
        ("mass_spring_damper", {"max_steps": -5}, "max_steps must be >= 1, got -5"),
        ("mass_spring_damper", {"mass": 0}, "mass must be > 0"),
        ("mass_spring_damper", {"damping": -0.1}, "damping must be >= 0"),
        ("mass_spring_damper", {"dt": float("nan")}, "dt must be a finite number"),
        ("mass_spring_damper", {"force_limit": "big"}, "force_limit must be a finite number"),
        ("mass_spring_damper", {"eval_goals": ((1, 2, 3),)}, "eval_goals must have shape N x 2"),
        ("mass_spring_damper", {"physics": "euler"}, "physics must be one of closed_form, mjx"),
        ("robot_arm", {"link_lengths": (1, 2)}, "link_lengths must have shape 3"),
        ("robot_arm", {"link_lengths": (1, -2, 1)}, "link_lengths must be > 0"),
        ("robot_arm", {"goal_low": (2, 0, 0)}, "goal_low must be <= goal_high"),
        ("robot_arm", {"num_eval_episodes": 0}, "num_eval_episodes must be >= 1"),
        ("quadcopter", {"mass": -1.0}, "mass must be > 0"),
        ("quadcopter", {"inertia": (0.01, float("inf"), 0.02)}, "inertia must hold finite numbers"),
        ("quadcopter", {"max_steps": 2.5}, "max_steps must be a whole number"),
        ("quadcopter", {"rigid_body": "euler"}, "rigid_body must be one of closed_form, mjx"),
        ("quadcopter", {"voltage_limits": (15.0, 0.1)}, "low < high"),
    ],
)
def test_bad_env_settings_are_refused_with_the_valid_range(name, overrides, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        envs.make(name, **overrides)


def test_every_default_and_variant_is_valid():
    for name in envs.names():
        for variant in envs.variants(name):
            envs.make(name, variant=variant)
    envs.make("quadcopter", mass=1.2, inertia=(0.02, 0.02, 0.03))  # the optional fields take values too
