"""Stage 2's central claim on the core API alone: an OPCET built for compact, well-separated
targets makes EM on its q samples land on those targets (paper Sec. III-2, Fig. 3(c)).

The alignment is computed here, independently of `targets.align_rmse`: the mean over the target
centres of the distance to the nearest fitted centre (rad).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.distance import cdist

from catalyst_cli.core.excitation import OpcetParams, optimize_opcet
from catalyst_cli.core.mixture import fit_gaussian_mixture

CATALYST = yaml.safe_load((Path(__file__).resolve().parents[1] / "conf" / "trajectory"
                           / "catalyst.yaml").read_text())
# Two joints, both carrying the targets (no free joint: its block would only add time).
LIM = (np.full(2, -1.5), np.full(2, 1.5), np.full(2, 5.0), np.full(2, 30.0))
# conf/trajectory/catalyst.yaml shrunk: 40 s at 100 Hz, 40 low harmonics plus two high ones (as
# the config's harmonics_extra, for l_s), one start. With 20 s and 6 + 2 harmonics the transits
# between targets filled ~30 % of the samples and the alignment was 0.084 rad; horizon and
# harmonics are what buy dwell time (20 s, 20 harmonics: 0.049; 40 s, 40: 0.021; + [60, 80]: 0.013).
SIZES = dict(t_fin=40.0, dt=0.01, n_sinu=40, harmonics_extra=[60, 80], n_grid=800, n_starts=1,
             max_iter=150)
STD = 0.05  # rad, each target's standard deviation
LAYOUT = np.array([[-0.6, -0.6], [0.6, -0.6], [0.0, 0.6], [0.7, 0.7]])
OTHER = np.array([[-0.9, 0.3], [0.2, -0.2], [0.9, -0.9], [-0.3, 1.0]])  # the negative control's
# Measured with these settings on the layouts LAYOUT + _jitter(s), s = 0..9 (OPCET, EM and
# jitter seeded by s): fresh EM 0.0100-0.0154 rad, EM started at the targets 0.0102-0.0154 rad
# (s = 0, the layout tested: 0.0119 and 0.0120); each of those trajectories scored against OTHER,
# targets it was not built for: 0.49-0.66 rad (the test's control, built for OTHER and scored
# against MEANS: 0.71 and 0.73). The bound is 2.3x the worst measured value, 1.4x below the
# targets' std and 14x below the weakest control.
BOUND = 0.035


def _params() -> OpcetParams:
    names = {f.name for f in dataclasses.fields(OpcetParams)}
    return OpcetParams(**{**{k: v for k, v in CATALYST.items() if k in names}, **SIZES})


def _jitter(seed: int) -> np.ndarray:
    return np.random.default_rng(100 + seed).uniform(-0.1, 0.1, size=LAYOUT.shape)


def _targets(means: np.ndarray):
    C = len(means)
    return np.full(C, 1.0 / C), means, np.stack([STD**2 * np.eye(2)] * C), np.array([0, 1])


def _alignment(fitted: np.ndarray, targets: np.ndarray) -> float:
    """Mean over the targets of the distance to the nearest fitted centre (rad)."""
    return float(cdist(targets, fitted).min(axis=1).mean())


def _fits(q: np.ndarray, targets: np.ndarray, seed: int) -> dict[str, float]:
    """Alignment of EM started at the targets and of a fresh EM (seeded k-means, 3 starts)."""
    C = len(targets)
    guided = fit_gaussian_mixture(q, C, max_iter=500, tol=1e-4, random_state=seed,
                                  means_init=targets)
    fresh = fit_gaussian_mixture(q, C, max_iter=500, tol=1e-4, n_init=3, random_state=seed)
    return {"target_init": _alignment(guided.means, targets),
            "fresh": _alignment(fresh.means, targets)}


SEED = 0
MEANS = LAYOUT + _jitter(SEED)


@pytest.fixture(scope="module")
def scores():
    q = optimize_opcet(_params(), LIM, _targets(MEANS), seed=SEED).q
    return _fits(q, MEANS, SEED)


@pytest.mark.parametrize("start", ["target_init", "fresh"])
def test_em_on_the_opcet_lands_on_its_targets(scores, start):
    """(a) EM initialised at the targets, (b) fresh EM: both land within BOUND of every target
    on average (measured values: see BOUND)."""
    assert scores[start] < BOUND


def test_a_trajectory_built_for_other_targets_fails_the_bound():
    """Negative control: the same optimiser and settings, built for OTHER, scored against MEANS.
    If the bound passed here, it would not be evidence that the OPCET follows its targets."""
    q_other = optimize_opcet(_params(), LIM, _targets(OTHER), seed=SEED).q
    scores = _fits(q_other, MEANS, SEED)
    assert min(scores.values()) > 5 * BOUND
