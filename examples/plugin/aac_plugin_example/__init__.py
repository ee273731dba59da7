"""An aac-jax plug-in: an agent (``fixed_sac``), an adviser kind (``leaky``) and an env (``point_line``).

Installed, the entry points of ``pyproject.toml`` make aac-jax find all three by name. Imported as a
module (``aac-jax ... --plugin aac_plugin_example``), this file registers them itself, by the same
``module:Name`` references: nothing is imported until a command asks for one of them.
"""

from aac_jax import agents, envs
from aac_jax.advising import registry as adviser_kinds

agents.register("fixed_sac", "aac_plugin_example.agent:FixedTemperatureSAC")
adviser_kinds.register("leaky", "aac_plugin_example.kind:KIND")
envs.register("point_line", "aac_plugin_example.env:PointLine")
