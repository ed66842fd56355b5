"""Stage 2 (Algorithm 2): the Operating-Point-Centred Excitation Trajectory (OPCET) and its losses.

`optimize_opcet` minimises Eq. 8 under the hard limits; `losses` holds Eqs. 9-14; `targets`
the ill-centred targets and the Fig. 3(c) alignment measure.
"""

from catalyst_cli.core.excitation._basis import HarmonicBasis
from catalyst_cli.core.excitation._limits import check_reach
from catalyst_cli.core.excitation._params import OpcetParams
from catalyst_cli.core.excitation.optimise import OpcetResult, optimize_opcet

__all__ = ["HarmonicBasis", "OpcetParams", "OpcetResult", "check_reach", "optimize_opcet"]
