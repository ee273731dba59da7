"""Flying a trained policy over MAVLink: the bridge (aac-jax fly), a PX4-like vehicle to fly
against (aac-jax sim-vehicle), the links, frames, per-tick policy and flight logs."""
