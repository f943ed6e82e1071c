import numpy as np
import pytest

from spinbot import dataset, identify
from spinbot.model import build_model, read_params
from spinbot.simulate import GenerateConfig, generate_dataset


def test_course_dataset_theta(course_data):
    ds = dataset.read(course_data)
    assert len(ds) == 100
    f = identify.fit(ds, "rigid")
    np.testing.assert_allclose(f.theta, [-0.07297389, 1.6496578, 15.09510441], rtol=0, atol=1e-6)
    assert f.g == pytest.approx(9.5739573, abs=1e-6)
    np.testing.assert_allclose(f.rmse, [0.23, 12.4, 5.9], rtol=0.05)
    assert any("negative" in v for v in f.verdicts)
    assert any("far from 9.81" in v for v in f.verdicts)


def test_course_dataset_rotor_term_supported(course_data):
    ds = dataset.read(course_data)
    train, test = identify.split_holdout(ds)
    support = {r["term"]: r for r in identify.term_support(train, test)}
    assert support["rotor"]["supported"]
    f = identify.fit(ds, "rotor")
    assert f.rmse[1] < 1.0  # from 12.4 N m without it


def test_design_matrix_layout():
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(size=(3, 4, 3))
    phi = identify.features(q, qd, qdd)
    assert phi.shape == (4, 3, 3)
    n = 1
    np.testing.assert_allclose(phi[n, 0], [qdd[n, 0], qdd[n, 0], 1])
    np.testing.assert_allclose(
        phi[n, 1], [0, 2 * qd[n, 2] * qd[n, 1] * q[n, 2] + q[n, 2] ** 2 * qdd[n, 1], 0])
    np.testing.assert_allclose(phi[n, 2], [0, qdd[n, 2] - q[n, 2] * qd[n, 1] ** 2, 0])


@pytest.mark.parametrize("m1,m2,g", [(1.0, 1.5, 9.81), (0.4, 2.3, 3.71)])
def test_recovers_rigid_parameters_noise_free(m1, m2, g):
    ds = generate_dataset(GenerateConfig(samples=500, trajectories=2,
                                         overrides=dict(m1=m1, m2=m2, g=g)))
    f = identify.fit(ds, "rigid")
    np.testing.assert_allclose([f.m1, f.m2, f.g], [m1, m2, g], rtol=1e-6)
    if g == 9.81:
        assert f.verdicts[0].startswith("plausible")
    else:  # an honest verdict: this is not Earth's gravity
        assert any("far from 9.81" in v for v in f.verdicts)


def test_recovers_grey_box_parameters_noise_free():
    ov = dict(damping=(0.5, 0.2, 0.3), rotor_inertia=0.05, friction=(1.0, 0.4, 2.0))
    ds = generate_dataset(GenerateConfig(samples=4000, trajectories=3, overrides=ov, seed=1))
    f = identify.fit(ds, "viscous,coulomb,rotor", coulomb_deadband=0.3)
    p = read_params(build_model(**ov))
    truth = dict(m1=p.m1, m2=p.m2, b1=0.5, b2=0.2, b3=0.3, F1=1.0, F2=0.4, F3=2.0, I2=0.05)
    got = dict(zip(f.names, f.theta, strict=True))
    for k, v in truth.items():
        assert got[k] == pytest.approx(v, rel=1e-6), k
    assert f.g == pytest.approx(9.81, rel=1e-6)


def test_with_output_noise_within_three_stderr():
    sigma = 0.2
    hits = []
    for seed in range(4):
        ds = generate_dataset(GenerateConfig(samples=2000, seed=seed, noise={"u": sigma}))
        f = identify.fit(ds, "rigid")
        err = np.abs(np.array([f.m1, f.m2, f.g]) - [1.0, 1.5, 9.81])
        se = np.array([f.stderr[0], f.stderr[1], f.g_stderr])
        assert np.all(se > 0)
        hits.append(err < 3 * se)
    assert np.mean(hits) > 0.9


def test_unexcited_mass_is_flagged():
    ds = generate_dataset(GenerateConfig(samples=400, seed=0))
    ds.qdd[:, 0] = 0.0  # as if q1 never accelerated
    ds.u[:, 0] = 2.5 * 9.81
    f = identify.fit(ds, "rigid")
    assert any("not identifiable" in v for v in f.verdicts)
    assert not np.isfinite(f.stderr[0])


def test_holdout_is_a_whole_trajectory():
    ds = generate_dataset(GenerateConfig(samples=100, trajectories=3))
    train, test = identify.split_holdout(ds)
    assert set(test.traj) == {2} and set(train.traj) == {0, 1}
    one = generate_dataset(GenerateConfig(samples=100))
    tr, te = identify.split_holdout(one)
    assert tr.t.max() < te.t.min()
