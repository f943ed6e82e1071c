"""The grey-box term test: no terms the simulation lacks, every term it has (docs' magnitudes)."""

import numpy as np
import pytest

from spinbot import identify
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.identification import termtest, validation


def _supported(ds):
    train, test = identify.split_holdout(ds)
    return {r["term"] for r in identify.term_support(train, test) if r["supported"]}


def test_noise_free_positions_support_no_term():
    """The issue's case: `spinbot generate --samples 3000 --trajectories 3 --seed 2`, identified
    with --differentiate savgol, once called viscous, Coulomb and rotor supported."""
    ds = generate_dataset(GenerateConfig(samples=3000, trajectories=3, seed=2))
    assert _supported(identify.differentiate(ds, 21, 3)) == set()


def test_parallel_filter_makes_joint_one_exact():
    """u1 = (m1 + m2)(qdd1 + g) is linear: with the torques through the filter the derivative
    applies to the held accelerations, it holds exactly on derived qdd."""
    ds = generate_dataset(GenerateConfig(samples=1000, trajectories=2, seed=0,
                                         differentiate="savgol"))
    raw = identify.fit(ds)
    filt = identify.fit(termtest.parallel_filter(ds))
    assert raw.rmse[0] > 0.05
    assert filt.rmse[0] < 1e-8
    assert filt.g == pytest.approx(9.81, rel=1e-9)
    assert np.all(filt.rmse[1:] < 0.5 * raw.rmse[1:])
    h = termtest.torque_filter(21, 3, 0.002)
    assert h.sum() == pytest.approx(1.0) and np.allclose(h, h[::-1])


def test_rates_quick():
    rows = validation.term_rates(1, logs=("logged, torque noise", "positions, noise-free"))
    for r in rows:
        for term, rate in r["supported"].items():
            want = 1.0 if term == r["present"] else 0.0
            assert rate == want, (r["log"], r["present"], term, rate)


@pytest.mark.slow
def test_rates_many_seeds():
    """The table of docs/spinbot.md: false positives <= 5 %, detection >= 95 %."""
    for r in validation.term_rates(10):
        for term, rate in r["supported"].items():
            if term == r["present"]:
                assert rate >= 0.95, (r["log"], term, rate)
            else:
                assert rate <= 0.05, (r["log"], r["present"], term, rate)
