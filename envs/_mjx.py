"""Import MJX once, quietly: mujoco.mjx prints to stdout when the optional warp backend is absent,
which would corrupt the JSON that `aac-jax envs --json` writes."""

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401
