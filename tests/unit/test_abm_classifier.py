"""State classifiers: the ideal one (the quantized vector is the class) and ART2-A."""
import itertools

import msgpack
import numpy as np
import pytest

from services.abm.classifier import (ART2A, IdealClassifier, classifier_from_state_dict,
                                     make_classifier)

SENSOR_PATTERNS = [np.array(p) for p in itertools.product((-1, 0, 1), repeat=4)]  # 81


def test_ideal_classifier_is_the_quantized_vector():
    c = make_classifier("ideal")
    assert c([1, -1, 0, 1]) == (1, -1, 0, 1)
    assert c(np.array([1.0, 0.0])) == (1, 0)
    assert hash(c([1, 0])) == hash((1, 0))
    with pytest.raises(ValueError):
        c([0.5, 1])
    c.load_state_dict(c.state_dict())


def test_art2a_vigilance_controls_number_of_categories():
    counts = []
    for rho in (0.3, 0.6, 0.8, 0.95, 0.999):
        net = ART2A(rho=rho, beta=0.0)
        for x in SENSOR_PATTERNS:
            net(x)
        counts.append(net.n_categories)
    assert counts == sorted(counts) and counts[0] < counts[-1]
    assert counts[-1] == len(SENSOR_PATTERNS)   # rho ~ 1: every distinct pattern its own class


def test_art2a_fast_commit_uses_normalized_input():
    net = ART2A(rho=0.9)
    x = np.array([1, -1, 0, 1])
    assert net(x) == 0
    assert np.allclose(net.weights[0], net.preprocess(x))
    assert np.linalg.norm(net.weights[0]) == pytest.approx(1.0)


def test_art2a_resonance_near_input_joins_category():
    net = ART2A(rho=0.9, complement=False, theta=0.0)
    x = np.array([1.0, 0.8, 0.1, 0.0, 0.5])
    j = net(x)
    assert net(x + np.array([0.02, -0.03, 0.0, 0.01, 0.0])) == j   # resonance
    assert net(np.array([0.0, 0.0, 1.0, 1.0, 0.0])) != j          # far: new category
    assert net.n_categories == 2


def test_art2a_slow_recode_moves_weights_toward_input():
    net = ART2A(rho=0.8, beta=0.2, complement=False, theta=0.0)
    x = np.array([1.0, 1.0, 0.0, 0.2])
    y = np.array([1.0, 0.7, 0.3, 0.2])
    j = net(x)
    w_old = net.weights[j].copy()
    iy = net.preprocess(y)
    assert net(y) == j
    w_new = net.weights[j]
    assert w_new @ iy > w_old @ iy                                # closer to the input
    assert np.linalg.norm(w_new) == pytest.approx(1.0)
    psi = np.where(w_old > 0.0, iy, 0.0)                          # w_old[2] = 0: masked
    assert psi[2] == 0.0 and iy[2] > 0.0
    expect = 0.2 * psi / np.linalg.norm(psi) + 0.8 * w_old
    assert np.allclose(w_new, expect / np.linalg.norm(expect))    # w = N(beta N(psi) + (1-beta) w)
    frozen = ART2A(rho=0.8, beta=0.0, complement=False, theta=0.0)
    frozen(x)
    w0 = frozen.weights[0].copy()
    frozen(y)
    assert np.array_equal(frozen.weights[0], w0)


def test_art2a_contrast_enhancement_zeroes_small_components():
    net = ART2A(complement=False, theta=0.3)
    i = net.preprocess([1.0, 0.1, 1.0, 0.05])
    assert i[1] == 0.0 and i[3] == 0.0 and np.linalg.norm(i) == pytest.approx(1.0)


def test_art2a_learn_false_only_looks_and_cap():
    net = ART2A(rho=0.99)
    net([1, 1, 1, 1])
    assert net.classify([-1, -1, -1, -1], learn=False) == -1 and net.n_categories == 1
    capped = ART2A(rho=0.999, max_categories=3)
    labels = {capped(x) for x in SENSOR_PATTERNS}
    assert capped.n_categories == 3 and labels == {0, 1, 2}


def test_art2a_state_dict_round_trip_continues_identically():
    rng = np.random.default_rng(0)
    xs = [SENSOR_PATTERNS[i] for i in rng.integers(81, size=200)]
    net = make_classifier("art2a", rho=0.9, beta=0.3)
    for x in xs[:100]:
        net(x)
    blob = msgpack.packb(net.state_dict(), use_bin_type=True)
    net2 = classifier_from_state_dict(msgpack.unpackb(blob, raw=False))
    assert [net(x) for x in xs[100:]] == [net2(x) for x in xs[100:]]
    assert np.array_equal(net.weights, net2.weights)
    with pytest.raises(ValueError):
        IdealClassifier().load_state_dict(net.state_dict())


def test_make_classifier_unknown():
    with pytest.raises(ValueError):
        make_classifier("kmeans")
