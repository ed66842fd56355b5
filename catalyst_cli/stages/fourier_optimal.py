"""Stage 2 of trajectory=fourier_optimal: a Fourier trajectory of maximal log det of the base
regressor's information matrix (the classical identification design)."""

from __future__ import annotations

import time

from catalyst_cli.base_set import base_set, full_regressor, regressor
from catalyst_cli.configured import centred_limits, core_errors, rest_pose


def build_fourier_optimal(ctx):
    """Stage 2 of trajectory=fourier_optimal: (t, q, qd, qdd) and the summary."""
    from catalyst_cli.core.excitation import OpcetParams
    from catalyst_cli.core.excitation.information import optimize_information

    cfg, t = ctx.cfg, ctx.cfg.trajectory
    reg = regressor(cfg)
    with core_errors("trajectory"):
        bm = base_set(cfg, reg, float(t.rank_tol), int(t.n_base_states))
    full = full_regressor(reg)

    rest = rest_pose(cfg)  # core plans around q = 0; the regressor needs the arm's own angles

    def base_regressor(q, qd, qdd):
        return full(q + rest, qd, qdd)[:, :, bm.independent]

    # The OPCET's settings object carries the basis, limit and optimiser keys; its loss weights
    # are unused (the information objective replaces Eq. 8).
    # (OpcetParams has no defaults: the OPCET-only ones are set to values it does not use here.
    # hessian_init stays SLSQP's own 1: the OPCETs' 0.01 was measured on Eq. 8, not on log det.)
    settings = OpcetParams(
        t_fin=t.t_fin, dt=t.dt, n_sinu=0, harmonic_first=1, harmonic_step=1, harmonics_extra=[],
        harmonics=list(t.harmonics), n_grid=t.n_grid, n_con=0, add_band=t.add_band,
        max_rows=t.max_rows, guard=t.guard, max_exchange=t.max_exchange,
        limit_margin=t.limit_margin, q_hard=True, n_starts=t.n_starts, n_starts_free=t.n_starts,
        max_iter=t.max_iter, ftol=t.ftol, hessian_init=1.0, start="sines", start_fill=t.start_fill,
        tour_transit=0.5, min_reach_fraction=t.min_reach_fraction, lambda_mu=0.0,
        lambda_l2=0.0, lambda_nll=0.0, lambda_iso=0.0, lambda_decol=0.0, w_r=0.0, w_s=0.0,
        eps=1e-6, eps_iso=1e-6, seed_offset=t.tag, start_jitter=0.0, jitter_draw=0)
    start = time.perf_counter()
    with ctx.reporter.task(f"stage2 {t.name}: log det over {bm.rank} base parameters", None):
        with core_errors("trajectory"):
            res = optimize_information(settings, list(centred_limits(cfg).values()),
                                       base_regressor, cfg.seed)
    summary = {"objective": "logdet", "n_base": bm.rank, "logdet": res.logdet,
               "logdet_start": res.logdet_start, "condition": res.condition,
               "condition_start": res.condition_start, "repair_scale": res.repair_scale,
               "n_iter": res.n_iter, "wall_s": round(time.perf_counter() - start, 3)}
    return (res.t, res.q + rest, res.qd, res.qdd), summary
