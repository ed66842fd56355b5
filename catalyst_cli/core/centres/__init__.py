"""Stage 1 (Algorithm 1): the optimal local-model centres psi_opt from the CAD inertia M(q).

`sweep` fits one GMM/GMR per C minimising Eq. 7 and `select_c_star` picks C by AIC;
`marginal_recovery` and `gate_geometry` say whether EM can find the centres (issue 20).
"""

from catalyst_cli.core.centres._recovery import gate_geometry, marginal_recovery
from catalyst_cli.core.centres._sweep import (CRITERIA, Stage1Fit, drop_constant_entries, fit_one,
                                             n_params, sample_configurations,
                                             select_c_star, sweep, upper_triangle)

__all__ = ["CRITERIA", "Stage1Fit", "drop_constant_entries", "fit_one", "gate_geometry",
           "marginal_recovery", "n_params", "sample_configurations", "select_c_star", "sweep",
           "upper_triangle"]
