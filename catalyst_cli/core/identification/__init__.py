"""Parametric identification: least squares on base inertial parameters plus friction.

`base_map` finds the base set by pivoted QR, `identify` fits it and reports its quality,
`ParametricModel` is the fitted feedforward with the PPLM's predict API. The regressor itself
comes from sim/ (MuJoCo); nothing here imports it.
"""

from catalyst_cli.core.identification._base import (BaseMap, Identification, base_map, identify,
                                                     joint_column_names, joint_columns)
from catalyst_cli.core.identification._model import ParametricModel

__all__ = ["BaseMap", "Identification", "ParametricModel", "base_map", "identify",
           "joint_column_names", "joint_columns"]
