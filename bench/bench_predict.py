"""PPLM prediction speed and accuracy against the `gmr` package on the same mixture parameters.

Model: a 27-component PPLM over [q, qd, qdd, tau] of a 3-DoF arm (9 inputs, 3 outputs), fitted on
every 18th row of a synthetic 180,001-row data set (the paper's 180 s at 1 kHz: multi-sine joint
states, torques from a closed-form inertia/gravity model). Queries: all 180,001 rows.

Rows (times are medians over repeats, PPLM and references interleaved in the same run; ratio is
value / reference, so 0.05 means 20 times faster):
  predict_gmr_180001 / predict_plain_180001 / predict_pplm_180001: batch conditional mean;
  predict_rel_err_vs_gmr: max over outputs of max|pplm - gmr| / max|gmr|;
  latency_gmr_1 / latency_pplm_predict_1 / latency_pplm_predict_one: one sample.
`run_train()` (not part of `run()`: about a minute or more per fit) times one scikit-learn EM fit
of C = 27 on the whole 180,001 x 12 set.
"""

from __future__ import annotations

import time
import timeit

import numpy as np

from catalyst_cli.core.mixture._gaussian import log_gates, precision_cholesky
from catalyst_cli.core.mixture.gmr import PPLM

N_ROWS = 180_001
N_COMPONENTS = 27
REPEATS_BATCH = 5
REPEATS_GMR = 3


def dataset(n: int = N_ROWS, seed: int = 0):
    """Synthetic [q, qd, qdd] (n, 9) and tau (n, 3) of a yaw-pitch-pitch-like arm at 1 kHz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] * 1e-3
    amp = rng.uniform(0.05, 0.25, (5, 3))
    w = 2 * np.pi * rng.uniform(0.1, 1.5, (5, 3))
    ph = rng.uniform(0, 2 * np.pi, (5, 3))
    q = sum(a * np.sin(om * t + p) for a, om, p in zip(amp, w, ph))
    qd = sum(a * om * np.cos(om * t + p) for a, om, p in zip(amp, w, ph))
    qdd = sum(-a * om**2 * np.sin(om * t + p) for a, om, p in zip(amp, w, ph))
    c2, c3, c23 = np.cos(q[:, 1]), np.cos(q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    m11 = 0.3 + 0.4 * c2**2 + 0.2 * c23**2 + 0.3 * c2 * c23
    m22 = 0.6 + 0.3 * c3
    m23 = 0.1 + 0.15 * c3
    tau = np.stack([
        m11 * qdd[:, 0],
        m22 * qdd[:, 1] + m23 * qdd[:, 2] + 4.0 * c2 + 1.5 * c23,
        m23 * qdd[:, 1] + 0.1 * qdd[:, 2] + 1.5 * c23,
    ], axis=1) + 0.05 * qd * np.abs(qd)
    return np.hstack([q, qd, qdd]), tau


class PlainGMR:
    """Straightforward numpy GMR (shared log_gates, then one einsum), precomputed once."""

    def __init__(self, w, mu, cov, dx):
        self.w, self.mx, self.dx = w, mu[:, :dx], dx
        self.prec_chol = precision_cholesky(cov[:, :dx, :dx])
        self.A = cov[:, dx:, :dx] @ np.linalg.inv(cov[:, :dx, :dx])
        self.B = mu[:, dx:] - np.einsum("kjd,kd->kj", self.A, self.mx)

    def predict(self, X):
        log_h, _ = log_gates(X, self.w, self.mx, self.prec_chol)
        y_k = np.einsum("kjd,nd->nkj", self.A, X) + self.B[None]
        return np.einsum("nk,nkj->nj", np.exp(log_h), y_k)


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _per_call(fn, number, repeats=7):
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeats))) / number


def fitted_model(X, Y):
    start = time.perf_counter()
    model = PPLM(n_components=N_COMPONENTS, n_init=1, random_state=0).fit(X[::18], Y[::18])
    return model, time.perf_counter() - start


def run() -> list[dict]:
    import gmr

    X, Y = dataset()
    model, fit_s = fitted_model(X, Y)
    w, mu, cov, dx = model.weights_, model.means_, model.covariances_, model.n_inputs_
    ref = gmr.GMM(n_components=w.size, priors=w, means=mu, covariances=cov)
    idx = np.arange(dx)
    plain = PlainGMR(w, mu, cov, dx)

    y_pplm, y_gmr, y_plain = model.predict(X), ref.predict(idx, X), plain.predict(X)
    t_gmr, t_plain, t_pplm = [], [], []
    for _ in range(REPEATS_GMR):  # interleaved, so that load on the machine hits all alike
        t_gmr.append(_median_time(lambda: ref.predict(idx, X), 1))
        t_plain.append(_median_time(lambda: plain.predict(X), 1))
        t_pplm.append(_median_time(lambda: model.predict(X), REPEATS_BATCH))
    t_gmr, t_plain, t_pplm = (float(np.median(t)) for t in (t_gmr, t_plain, t_pplm))
    scale = np.abs(y_gmr).max(axis=0)
    rel_gmr = float((np.abs(y_pplm - y_gmr).max(axis=0) / scale).max())
    rel_plain = float((np.abs(y_plain - y_gmr).max(axis=0) / scale).max())

    x1 = X[1000:1001].copy()
    x0 = x1[0].copy()
    lat_gmr = _per_call(lambda: ref.predict(idx, x1), 20, 5)
    lat_pred = _per_call(lambda: model.predict(x1), 2000)
    lat_one = _per_call(lambda: model.predict_one(x0), 2000)

    shape = f"{N_ROWS}x{dx} -> {mu.shape[1] - dx}, C={w.size}"
    note_fit = f"model fitted on {len(X[::18])} rows in {fit_s:.1f} s"
    return [
        {"name": "predict_gmr_180001", "value": t_gmr, "unit": "s", "reference": None,
         "ratio": None, "note": f"gmr {gmr.__version__} GMM.predict, {shape}"},
        {"name": "predict_plain_180001", "value": t_plain, "unit": "s",
         "reference": "predict_gmr_180001", "ratio": t_plain / t_gmr,
         "note": f"plain numpy (log_gates + einsum); max rel. diff vs gmr {rel_plain:.1e}"},
        {"name": "predict_pplm_180001", "value": t_pplm, "unit": "s",
         "reference": "predict_gmr_180001", "ratio": t_pplm / t_gmr,
         "note": f"{t_gmr / t_pplm:.0f}x faster than gmr, {t_plain / t_pplm:.1f}x than plain; "
                 f"{note_fit}"},
        {"name": "predict_rel_err_vs_gmr", "value": rel_gmr, "unit": "rel", "reference": None,
         "ratio": None, "note": "max over outputs of max|pplm - gmr| / max|gmr|"},
        {"name": "latency_gmr_1", "value": lat_gmr * 1e6, "unit": "us", "reference": None,
         "ratio": None, "note": "gmr GMM.predict on one row"},
        {"name": "latency_pplm_predict_1", "value": lat_pred * 1e6, "unit": "us",
         "reference": "latency_gmr_1", "ratio": lat_pred / lat_gmr,
         "note": f"PPLM.predict(X[i:i+1]), {lat_gmr / lat_pred:.0f}x faster than gmr"},
        {"name": "latency_pplm_predict_one", "value": lat_one * 1e6, "unit": "us",
         "reference": "latency_gmr_1", "ratio": lat_one / lat_gmr,
         "note": f"PPLM.predict_one(x), {lat_gmr / lat_one:.0f}x faster than gmr"},
    ]


def run_train(em: str = "sklearn") -> list[dict]:
    """One EM fit (n_init=1) of C = 27 on the full 180,001 x 12 data set; call by hand."""
    X, Y = dataset()
    start = time.perf_counter()
    model = PPLM(n_components=N_COMPONENTS, n_init=1, random_state=0, em=em).fit(X, Y)
    fit_s = time.perf_counter() - start
    return [{"name": f"train_{em}_180001", "value": fit_s, "unit": "s", "reference": None,
             "ratio": None, "note": f"one EM fit, C={N_COMPONENTS}, {model.n_iter_} iterations, "
                                    f"converged={model.converged_}, loglik {model.loglik_:.4f}"}]


if __name__ == "__main__":
    for row in run():
        print(row)
