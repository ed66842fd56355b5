"""Stage 1 (Algorithm 1): the optimal local-model centres psi_opt from the CAD inertia M(q).

`sweep` fits one GMM/GMR per C minimising Eq. 7 and `select_c_star` picks C by AIC; `search` fits
a coarse grid of C and refines around the AIC minimum instead (for arms where the sweep is dear);
`marginal_recovery` and `gate_geometry` say whether EM can find the centres.
"""

from catalyst_cli.core.centres._recovery import gate_geometry, marginal_recovery
from catalyst_cli.core.centres._sweep import (CRITERIA, Stage1Fit, drop_constant_entries, fit_one,
                                             n_params, sample_configurations,
                                             select_c_star, sweep, upper_triangle)
from catalyst_cli.core.centres._search import check_grid, search

__all__ = ["CRITERIA", "Stage1Fit", "check_grid", "drop_constant_entries", "fit_one",
           "gate_geometry", "marginal_recovery", "n_params", "sample_configurations", "search",
           "select_c_star", "sweep", "upper_triangle"]
