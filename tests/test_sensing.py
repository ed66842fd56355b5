"""sensing=gaussian|encoder: the encoder's quantised q and Butterworth-differentiated q̇, q̈
against closed forms (zero-phase offline, causal in the loop), on the real plant, in the keys and
at the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.signal import freqz

from catalyst_cli.config import compose
from catalyst_cli.core import differentiate
from catalyst_cli.core.sensing import Encoder
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
from reliability_tools import in_process

DT = 1e-3  # s, the 1 kHz loop
COUNTS = 2 ** 14
CUTOFF = 20.0  # Hz
TINY = ("experiment=tiny", "trajectory=cubic")


def _sinusoid(f_hz: float, amplitude: float, seconds: float):
    t = np.arange(int(round(seconds / DT)) + 1) * DT
    w = 2 * np.pi * f_hz
    return t, w, amplitude * np.sin(w * t)


def _l1_gain(operator, n: int = 4001) -> float:
    """The worst-case (sup-norm to sup-norm) gain of a linear, shift-invariant operator on
    signals: the l1 norm of its response to a unit impulse in the middle of a long record."""
    x = np.zeros(n)
    x[n // 2] = 1.0
    return float(np.abs(operator(x)).sum())


# -- (a) closed forms ----------------------------------------------------------------------------
def test_zero_phase_qdd_of_a_quantised_sinusoid_is_the_squared_butterworth_response():
    """filtfilt passes the Butterworth's magnitude squared with no phase; the central
    differences (np.gradient) twice pass (sin(ω dt) / dt)², also real. The quantisation error,
    at most half a count, reaches q̈ through the same linear operator: at most half a count times
    the operator's l1 gain (the tolerance)."""
    f, A = 15.0, 0.01  # a frequency where |H|² = 0.77 matters; 26 counts of amplitude
    t, w, q = _sinusoid(f, A, 6.0)
    enc = Encoder(counts_per_rev=COUNTS, cutoff_hz=CUTOFF, tau_noise=0.0, dt=DT)
    qq, qd, qdd = enc.offline(q[:, None])
    b, a = differentiate.butterworth(DT, CUTOFF)
    _, H = freqz(b, a, worN=[w * DT])
    gain2 = float(np.abs(H[0]) ** 2)
    D2 = (np.sin(w * DT) / DT) ** 2
    expected = -A * D2 * gain2 * np.sin(w * t)

    tol = enc.resolution / 2 * _l1_gain(lambda x: differentiate.derivatives(x, DT, CUTOFF)[1])
    tol += 1e-6 * A * w ** 2  # round-off of filtfilt's steady state
    middle = slice(int(0.5 / DT), -int(0.5 / DT))  # away from filtfilt's padded ends
    err = np.abs(qdd[middle, 0] - expected[middle])
    assert err.max() <= tol, (err.max(), tol)
    # the tolerance is tight enough to tell the filter apart: no filter at all (|H|² = 1) or
    # the textbook -Aω² would each miss by far more than it
    assert abs(1 - gain2) * A * w ** 2 > 5 * tol
    # and q̇ likewise: -> A sin(ω dt)/dt |H|² cos(ωt), in phase
    expected_qd = A * np.sin(w * DT) / DT * gain2 * np.cos(w * t)
    tol_qd = enc.resolution / 2 * _l1_gain(lambda x: differentiate.derivatives(x, DT, CUTOFF)[0])
    assert np.abs(qd[middle, 0] - expected_qd[middle]).max() <= tol_qd + 1e-6 * A * w


def _fit_sinusoid(t, y, w):
    """(amplitude, phase) of the least-squares fit y ≈ amp sin(ω t + phase)."""
    X = np.column_stack([np.sin(w * t), np.cos(w * t)])
    (s, c), *_ = np.linalg.lstsq(X, y, rcond=None)
    return float(np.hypot(s, c)), float(np.arctan2(c, s))


@pytest.mark.parametrize("loop_cutoff", [None, 100.0])
def test_the_loop_q_dot_lags_by_the_butterworth_phase_and_keeps_its_amplitude(loop_cutoff):
    """Sample by sample, as the control loop measures: quantised q, the backward difference
    D(ω) = (1 − e^{−jω dt}) / dt (a derivative half a sample late), then the causal
    Butterworth H(ω) (freqz, the oracle) at cutoff_hz, or at loop_cutoff_hz where it is set.
    The steady q̇ is A |H D| sin(ω t + arg H + arg D)."""
    f, A = 15.0, 0.05  # 130 counts: the worst-case phase error tol / amp is 0.02 rad at 100 Hz
    t, w, q = _sinusoid(f, A, 6.0)
    enc = Encoder(counts_per_rev=COUNTS, cutoff_hz=CUTOFF, tau_noise=0.0, dt=DT,
                  loop_cutoff_hz=loop_cutoff)
    sensor = enc.loop(q[:1])
    seen = np.empty((len(t), 2))
    for k in range(len(t)):
        sensor.measure(q[k:k + 1], seen[k])
    b, a = differentiate.butterworth(DT, loop_cutoff or CUTOFF)
    _, H = freqz(b, a, worN=[w * DT])
    H = complex(H[0])
    D = (1 - np.exp(-1j * w * DT)) / DT
    steady = slice(int(0.5 / DT), None)  # the start's transient has decayed (10 time constants)
    amp, phase = _fit_sinusoid(t[steady], seen[steady, 1], w)

    # worst-case quantisation error through the difference + causal filter, as in the zero-phase
    # test; the fit's amplitude and phase are off by at most that much (phase: over amplitude)
    B, Aa = np.convolve(b, [1.0, -1.0]) / DT, a
    from scipy.signal import lfilter
    tol = enc.resolution / 2 * _l1_gain(lambda x: lfilter(B, Aa, x))
    assert abs(amp - A * abs(H * D)) <= tol
    assert abs(np.angle(np.exp(1j * (phase - np.angle(H * D))))) <= tol / amp
    # the lag is the Butterworth's (about 1.2 rad at 20 Hz, 0.2 rad at 100 Hz), not zero: the
    # loop cannot look ahead
    assert np.angle(H) < -0.2 and abs(phase - np.pi / 2) > 0.2 > 5 * tol / amp
    # the record's derivative stays zero-phase at cutoff_hz whatever the loop's filter
    np.testing.assert_array_equal(enc.offline(q[:, None])[1][:, 0],
                                  differentiate.derivatives(enc.quantise(q), DT, CUTOFF)[0])
    # the measured q is the quantised one
    assert np.array_equal(seen[:, 0], enc.quantise(q))


def test_the_sample_by_sample_filter_is_scipy_lfilter_and_causal():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.standard_normal((3000, 2)), axis=0) * 1e-3 + [0.2, -1.0]
    diff = differentiate.CausalDifferentiator(DT, CUTOFF, x[0])
    out = np.empty(2)
    steps = np.array([diff.step(row, out).copy() for row in x])
    batch = differentiate.causal_derivative(x, DT, CUTOFF)
    np.testing.assert_allclose(steps, batch, rtol=0, atol=1e-9)
    # at rest it reads 0, and no sample depends on a later one
    assert np.all(steps[0] == 0)
    later = x.copy()
    later[2000:] += 1.0
    np.testing.assert_array_equal(differentiate.causal_derivative(later, DT, CUTOFF)[:2000],
                                  batch[:2000])


# -- (b) quantisation, and (d) on the real plant ------------------------------------------------------
@pytest.fixture(scope="module")
def plant_runs():
    """One computed-torque run (collect's loop) and one tracking run (evaluate's) of the real
    plant=default arm under sensing=encoder, 3 s each."""
    from catalyst_cli.configured import cad_model, make_plant, rest_pose
    from catalyst_cli.sim import run_computed_torque, run_feedforward_tracking
    from catalyst_cli.stages import sensing

    cfg = compose(TINY + ("sensing=encoder",))
    plant, nominal = make_plant(cfg), cad_model(cfg)
    t = np.arange(3001) * DT
    T = t[-1]
    shape = np.sin(np.pi * t / T) ** 2  # rest to rest
    q = 0.4 * np.outer(np.sin(2 * np.pi * 0.7 * t) * shape, [1.0, -1.0, 1.0]) + rest_pose(cfg)
    qd = np.gradient(q, DT, axis=0)
    qdd = np.gradient(qd, DT, axis=0)
    sensor = sensing.sensor(cfg, DT)
    ctc = run_computed_torque(plant, nominal, q, qd, qdd, kp=400.0, kd=40.0, dt=DT,
                              rng=np.random.default_rng(0), range_margin=0.1, sensor=sensor)
    ff = nominal.inverse_dynamics(q, qd, qdd) - nominal.bias(q, qd)
    track = run_feedforward_tracking(plant, nominal, q, qd, qdd, ff, kp=5.0, kd=0.5, dt=DT,
                                     rng=np.random.default_rng(1), range_margin=0.1,
                                     sensor=sensor)
    return dict(cfg=cfg, sensor=sensor, nominal=nominal, ref=(q, qd, qdd), ctc=ctc, track=track)


def test_measured_q_is_a_whole_number_of_counts(plant_runs):
    step = 2 * np.pi / plant_runs["cfg"].sensing.counts_per_rev
    for run in (plant_runs["ctc"], plant_runs["track"]):
        counts = run["q"] / step
        assert np.abs(counts - np.rint(counts)).max() < 1e-6
        assert np.abs(run["q"] - run["q_true"]).max() <= step / 2 + 1e-12
        # the true state is not on the grid: the quantisation did something
        assert np.abs(run["q_true"] / step - np.rint(run["q_true"] / step)).max() > 0.1


def test_the_recorded_q_dot_is_smooth_and_the_loop_sees_the_causal_one(plant_runs):
    """The record's q̇ is zero-phase: its error against the plant's true q̇ is quantisation
    noise through the filter, predicted at 20 Hz as (step / sqrt 12) · sqrt(2 dt (2π)² f_c³ π /
    (8 sqrt 2)) = 1.4e-3 rad/s RMS (white quantisation error, filtfilt's |H|⁴), below the
    Gaussian sensing's qd_noise of 2e-3 rad/s. The loop's causal q̇ lags: its error is larger."""
    run = plant_runs["ctc"]
    step = 2 * np.pi / COUNTS
    predicted = (step / np.sqrt(12)) * np.sqrt(2 * DT * (2 * np.pi) ** 2 * CUTOFF ** 3
                                               * np.pi / (8 * np.sqrt(2)))
    assert predicted < 2e-3  # plant=default's qd_noise
    middle = slice(300, -300)
    rms = np.sqrt(np.mean((run["qd"] - run["qd_true"])[middle] ** 2, axis=0))
    assert np.all(rms < 2e-3), rms
    loop = np.sqrt(np.mean((run["qd_loop"] - run["qd_true"])[middle] ** 2, axis=0))
    assert np.all(loop > 3 * rms), (loop, rms)


def test_the_loop_terms_use_the_causal_measurement(plant_runs):
    """τ_FB is what the PD commanded from the loop's measurement (causal q̇), and collect's
    compensated torque takes the CAD terms Ĉq̇ + ĝ at that same measured state."""
    q, qd, _ = plant_runs["ref"]
    track = plant_runs["track"]
    n = len(track["q"])
    fb = 5.0 * (q[:n] - track["q"]) + 0.5 * (qd[:n] - track["qd_loop"])
    np.testing.assert_allclose(track["tau_fb"], fb, rtol=0, atol=1e-12)
    assert np.abs(track["tau_fb"] - (5.0 * (q[:n] - track["q"]) + 0.5 * (qd[:n] - track["qd"]))
                  ).max() > 1e-4
    ctc = plant_runs["ctc"]
    bias = plant_runs["nominal"].bias(ctc["q"], ctc["qd_loop"])
    np.testing.assert_allclose(ctc["tau"], ctc["tau_applied"] - bias, rtol=0, atol=1e-9)


# -- (c) keys -------------------------------------------------------------------------------------
# The config keys (code-independent) of these jobs before the sensing group existed.
BEFORE = {("collect", TINY): "d9468424ac22323c",
          ("evaluate", TINY): "58d5f05417b3f624",
          ("collect", TINY + ("plant=exact",)): "15195ac818385de0"}


def test_gaussian_sensing_leaves_every_key_as_it_was():
    from catalyst_cli.stages.collect import STAGE as COLLECT
    from catalyst_cli.stages.evaluate import STAGE as EVALUATE

    runner = Runner(Store(Path("/nonexistent")))
    for (stage, overrides), before in BEFORE.items():
        keys = runner.keys(Job(stage, overrides + ("sensing=gaussian",)))
        assert keys.config_key == before, (stage, overrides)
        assert keys == runner.keys(Job(stage, overrides))
    for stage in (COLLECT, EVALUATE):
        assert "sensing" not in stage.config(compose(TINY))
        keyed = stage.config(compose(TINY + ("sensing=encoder",)))
        assert keyed["sensing"]["name"] == "encoder"
    # an encoder moves collect and evaluate and everything downstream, not Stage 2
    enc = TINY + ("sensing=encoder",)
    assert runner.keys(Job("collect", enc)).config_key != BEFORE[("collect", TINY)]
    assert runner.keys(Job("evaluate", enc)).config_key != BEFORE[("evaluate", TINY)]
    assert runner.keys(Job("stage2", enc)) == runner.keys(Job("stage2", TINY))


# -- (e) bad values -------------------------------------------------------------------------------
@pytest.mark.parametrize("override, words", [
    ("sensing.counts_per_rev=0", "sensing.counts_per_rev=0: must be a positive whole number"),
    ("sensing.counts_per_rev=-4096", "sensing.counts_per_rev=-4096: must be a positive"),
    ("sensing.cutoff_hz=500", "sensing.cutoff_hz=500: must lie below 500 Hz, the Nyquist"),
    ("sensing.cutoff_hz=0", "sensing.cutoff_hz=0: must be a positive frequency"),
])
def test_a_bad_encoder_value_exits_2_in_one_line(tmp_path, override, words):
    code, out, err = in_process(["collect", *TINY, "sensing=encoder", override], tmp_path)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err, err
    assert not any(p.is_dir() for p in tmp_path.glob("collect/*"))


def test_the_encoder_refuses_what_the_config_would():
    with pytest.raises(ValueError, match="counts_per_rev"):
        Encoder(counts_per_rev=0, cutoff_hz=20.0, tau_noise=0.0, dt=DT)
    with pytest.raises(ValueError, match="Nyquist"):
        Encoder(counts_per_rev=COUNTS, cutoff_hz=500.0, tau_noise=0.0, dt=DT)


# -- (d) the pipeline ------------------------------------------------------------------------------
@pytest.mark.slow
def test_collect_and_evaluate_run_with_an_encoder(tmp_path):
    code, out, err = in_process(["evaluate", *TINY, "sensing=encoder"], tmp_path)
    assert code == 0, err
    runner = Runner(Store(tmp_path))
    collect = runner.keys(Job("collect", TINY + ("sensing=encoder",))).key
    data = pd.read_parquet(tmp_path / "collect" / collect / "dataset.parquet")
    step = 2 * np.pi / COUNTS
    q = data[["q1", "q2", "q3"]].to_numpy()
    assert np.abs(q / step - np.rint(q / step)).max() < 1e-6
    # the recorded q̇ is the zero-phase derivative of the recorded q
    qd, qdd = differentiate.derivatives(q, DT, CUTOFF)
    np.testing.assert_allclose(data[["qd1", "qd2", "qd3"]].to_numpy(), qd, atol=1e-9)
    np.testing.assert_allclose(data[["qdd1", "qdd2", "qdd3"]].to_numpy(), qdd, atol=1e-6)
    series = next((tmp_path / "evaluate").glob("*/series.parquet"))
    assert len(pd.read_parquet(series)) > 0
