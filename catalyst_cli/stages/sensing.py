"""The joint sensor of collect and evaluate, from the sensing config group (conf/sensing/)."""

from __future__ import annotations

from catalyst_cli.configured import core_errors, plain
from catalyst_cli.pipeline.base import Unused, drop_unused

# sensing=gaussian is the plant's own noise, as before the group existed: its section stays out
# of the keyed config, so every collect and evaluate key reads as it did.
UNUSED = (Unused("sensing", {"name": "gaussian"}, ("sensing",)),)


def keyed(config: dict) -> dict:
    """A stage's keyed config without the sensing section where it is the Gaussian default."""
    return drop_unused(config, UNUSED)


def sensor(cfg, dt: float):
    """The sensor the control runs take (``sim.run_*``'s ``sensor``): None for the plant's
    Gaussian noise, else a ``core.sensing.Encoder`` sampled every ``dt`` seconds."""
    section = plain(cfg.sensing)
    if section["name"] == "gaussian":
        return None
    from catalyst_cli.core.sensing import Encoder

    with core_errors("sensing"):
        return Encoder(counts_per_rev=int(section["counts_per_rev"]),
                       cutoff_hz=float(section["cutoff_hz"]), tau_noise=section["tau_noise"],
                       dt=float(dt), loop_cutoff_hz=section.get("loop_cutoff_hz"))
