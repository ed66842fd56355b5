"""Parametric identification: least squares on base inertial parameters plus friction.

`base_map` finds the base set by pivoted QR, `identify` fits it and reports its quality,
`fit_consistent` and `feasibility` add physical consistency (pseudo-inertias PSD),
`ParametricModel` is the fitted feedforward with the PPLM's predict API. The regressor itself
comes from sim/ (MuJoCo); nothing here imports it.
"""

from catalyst_cli.core.identification._base import (BaseMap, Identification, base_map, identify,
                                                     joint_column_names, joint_columns)
from catalyst_cli.core.identification._consistent import (ConsistentFit, Feasibility,
                                                           feasibility, fit_consistent,
                                                           min_eigenvalues, pseudo_inertia)
from catalyst_cli.core.identification._model import ParametricModel

__all__ = ["BaseMap", "ConsistentFit", "Feasibility", "Identification", "ParametricModel",
           "base_map", "feasibility", "fit_consistent", "identify", "joint_column_names",
           "joint_columns", "min_eigenvalues", "pseudo_inertia"]
