"""The LS-parametric model of ``train.model=ls`` bound to its robot: core's least-squares model
(core.identification) with sim's Pinocchio regressor and CAD bias terms, as ``Feedforward`` joins
the PPLM and the CAD terms. ``from catalyst_cli import ParametricModel``.
"""

from __future__ import annotations

import os

from catalyst_cli.core.identification import ParametricModel as _Parametric
from catalyst_cli.errors import BadInput
from catalyst_cli.sim.regressor import InertialRegressor


class ParametricModel(_Parametric):
    """The LS-parametric model bound to its robot; build it with `load`.

    Parameters
    ----------
    arrays, regressor, bias
        As core.identification.ParametricModel; `load` takes the regressor and the CAD bias
        terms from the URDF the file names.
    """

    @classmethod
    def load(cls, path) -> ParametricModel:
        """Read a model.npz written by ``train.model=ls``.

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        model : ParametricModel
            With the robot's regressor and CAD bias terms from the URDF the file names.

        Raises
        ------
        BadInput
            If the file is not an LS-parametric model (no robot_urdf).
        """
        arrays = cls.read_arrays(path)
        if "robot_urdf" not in arrays:
            raise BadInput(f"{os.fspath(path)}: not an LS-parametric model (no robot_urdf)")
        locked = {int(j): a for j, a in arrays.get("locked_joints", [])}  # none before issue 22
        reg = InertialRegressor(str(arrays["robot_urdf"]), arrays["gravity"], os.fspath(path),
                                locked)
        return cls(arrays, reg, reg.bias)
