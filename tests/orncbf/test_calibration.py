"""The safety margin δ (`orncbf.training.calibration`): the Clopper-Pearson bound against closed
forms, δ against a brute-force recount, and δ of a tiny model on a tiny real store."""

import math

import numpy as np
import pytest
import torch
from scipy.stats import binom

from orncbf.checkpoints.margin import MarginError, manifest_margin
from orncbf.model import CBFModel
from orncbf.store import DatasetReader
from orncbf.training import DatasetGeometry, model_config
from orncbf.training.calibration import (
    CalibrationError,
    calibrate,
    clopper_pearson_upper,
    fit_margin,
)
from schemas.train import parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec


@pytest.mark.parametrize("n", [1, 7, 300, 10_000])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
def test_the_bound_at_k_0_and_k_n_minus_1_is_the_closed_form(n, confidence):
    assert clopper_pearson_upper(0, n, confidence) == pytest.approx(1 - (1 - confidence) ** (1 / n), rel=1e-10)
    assert clopper_pearson_upper(n - 1, n, confidence) == pytest.approx(confidence ** (1 / n), rel=1e-10)
    assert clopper_pearson_upper(n, n, confidence) == 1.0


@pytest.mark.parametrize(("k", "n"), [(1, 10), (3, 50), (12, 1000), (250, 4000)])
def test_the_bound_is_the_rate_at_which_k_or_fewer_has_probability_one_minus_the_confidence(k, n):
    upper = clopper_pearson_upper(k, n, 0.95)
    assert binom.cdf(k, n, upper) == pytest.approx(0.05, rel=1e-8)


def brute_force_margin(h, value, epsilon, confidence):
    """The smallest candidate δ (0 or a value of h) whose recounted bound is <= ε: the count can only
    change at those values, so the smallest feasible δ is among them."""
    unsafe = value <= 0
    n = int(unsafe.sum())
    for delta in sorted({0.0, *[float(v) for v in h[unsafe] if v > 0]}):
        k = int(((h - delta > 0) & unsafe).sum())  # the false-safe count of orncbf.fit_metrics, at h − δ
        if clopper_pearson_upper(k, n, confidence) <= epsilon:
            return delta, k, n
    raise AssertionError("unreachable: at the largest h the count is 0")


@pytest.mark.parametrize("seed", range(8))
def test_the_margin_is_the_brute_force_one_and_no_smaller_delta_is_certified(seed):
    rng = np.random.default_rng(seed)
    size = int(rng.integers(400, 3000))
    value = rng.normal(0.0, 1.0, size)
    h = value + rng.normal(0.2, 0.5, size)  # a biased fit: some unsafe points look safe
    if seed % 2:
        h = np.round(h, 1)  # ties
    epsilon, confidence = [(0.01, 0.95), (0.05, 0.9), (0.02, 0.99)][seed % 3]
    fit = fit_margin(h[value <= 0], epsilon, confidence)
    delta, k, n = brute_force_margin(h, value, epsilon, confidence)
    assert (fit.delta, fit.false_safe, fit.nodes) == (delta, k, n)
    assert fit.upper_bound == clopper_pearson_upper(k, n, confidence) <= epsilon
    if fit.delta > 0:
        below = np.nextafter(fit.delta, 0.0)
        k_below = int(((h - below > 0) & (value <= 0)).sum())
        assert clopper_pearson_upper(k_below, n, confidence) > epsilon


def test_a_model_already_certified_gets_no_margin():
    fit = fit_margin(-np.linspace(0.1, 1.0, 1000), 0.01, 0.95)
    assert (fit.delta, fit.false_safe) == (0.0, 0)
    assert fit.upper_bound == pytest.approx(1 - 0.05 ** (1 / 1000))


def test_too_few_unsafe_nodes_is_an_error_naming_n_and_the_least_bound():
    with pytest.raises(CalibrationError, match=r"n = 100 .*1 - \(1 - 0.95\)\^\(1/100\) = 0.0295.*n >= 299"):
        fit_margin(np.zeros(100), 0.01, 0.95)
    with pytest.raises(CalibrationError, match="no patch node with V <= 0"):
        fit_margin(np.zeros(0), 0.01, 0.95)
    with pytest.raises(CalibrationError, match="epsilon = nan must be a number strictly between 0 and 1"):
        fit_margin(np.zeros(1000), math.nan, 0.95)
    with pytest.raises(CalibrationError, match="not finite at 1 of"):
        fit_margin(np.array([0.0] * 999 + [math.nan]), 0.01, 0.95)


def test_calibrating_a_tiny_model_on_a_tiny_store_recounts_the_same():
    store = cached_training_store()
    reader = DatasetReader(store)
    geometry = DatasetGeometry.from_reader(reader)
    spec = parse_train_spec(tiny_spec())
    torch.manual_seed(3)
    model = CBFModel(model_config(spec, geometry)).eval()
    positions = np.flatnonzero(reader.source_indices() >= 0)
    margin = calibrate(model, reader, positions, "all", 0.05, 0.95)

    # The recount: h of every sample at every patch node, straight from the store and the model.
    arrays = reader.read(positions, fields=("sdf", "value", "source_index"))
    states = torch.from_numpy(geometry.patch_states()).expand(len(positions), -1, -1)
    with torch.no_grad():
        h = model(torch.from_numpy(arrays["sdf"]), states, torch.tensor(geometry.origin), geometry.resolution)
    h, value = h.double().numpy(), arrays["value"].reshape(len(positions), -1)
    delta, k, n = brute_force_margin(h.ravel(), value.ravel(), 0.05, 0.95)
    assert (margin.delta, margin.false_safe, margin.nodes) == pytest.approx((delta, k, n), rel=1e-6)
    assert margin.upper_bound <= margin.epsilon == 0.05
    assert margin.costmaps == len(np.unique(arrays["source_index"])) == 6
    assert (margin.samples.store, margin.samples.split, margin.samples.observations) == (store, "all", len(positions))


def test_a_manifest_margin_must_be_a_certificate():
    good = {
        "delta": 0.1, "epsilon": 0.01, "confidence": 0.95, "nodes": 500, "false_safe": 0, "upper_bound": 0.006,
        "costmaps": 3, "samples": {"store": "s", "split": "val", "observations": 24},
    }  # fmt: skip
    margin = manifest_margin({"margin": good})
    assert margin is not None and margin.delta == 0.1 and manifest_margin({}) is None
    for change, message in (
        ({"upper_bound": 0.02}, "upper_bound = 0.02 exceeds epsilon = 0.01"),
        ({"false_safe": 501}, "false_safe = 501 must be <= nodes = 500"),
        ({"delta": math.inf}, "margin.delta = inf must be a finite number"),
        ({"delta": -0.1}, r"margin.delta = -0.1 must be >= 0"),
        ({"epsilon": 1.0}, r"margin.epsilon = 1.0 must lie strictly between 0 and 1"),
        ({"nodes": 2.5}, r"margin.nodes = 2.5 must be an int"),
        ({"samples": {"store": "s", "split": "train", "observations": 24}}, r"margin.samples.split = 'train' must be"),
        ({"margin": 1}, r"margin: unknown field 'margin'; accepted: \['certified_delta', 'confidence', 'costmaps'"),
    ):
        with pytest.raises(MarginError, match=message):
            manifest_margin({"margin": {**good, **change}})


def test_a_floor_raises_delta_and_recounts_the_certificate_at_it():
    rng = np.random.default_rng(5)
    h = rng.normal(-0.3, 0.2, 5000)  # h at unsafe nodes: most below zero, some above
    certified = fit_margin(h, 0.05, 0.95)
    assert certified.certified == certified.delta > 0
    floored = fit_margin(h, 0.05, 0.95, min_delta=certified.delta + 0.1)
    assert floored.delta == pytest.approx(certified.delta + 0.1) and floored.certified == certified.delta
    assert floored.false_safe == int((h - floored.delta > 0).sum()) < certified.false_safe
    assert floored.upper_bound == clopper_pearson_upper(floored.false_safe, h.size, 0.95) < certified.upper_bound
    # a floor below the certified δ changes nothing
    assert fit_margin(h, 0.05, 0.95, min_delta=certified.delta / 2) == certified
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(CalibrationError, match="min_delta = .* must be a finite number >= 0"):
            fit_margin(h, 0.05, 0.95, min_delta=bad)


def test_a_manifest_margin_records_its_floor_and_older_ones_read_as_none():
    old = {
        "delta": 0.1, "epsilon": 0.01, "confidence": 0.95, "nodes": 500, "false_safe": 0, "upper_bound": 0.006,
        "costmaps": 3, "samples": {"store": "s", "split": "val", "observations": 24},
    }  # fmt: skip
    margin = manifest_margin({"margin": old})
    assert margin is not None and (margin.min_delta, margin.certified_delta) == (0.0, None)
    floored = manifest_margin({"margin": {**old, "min_delta": 0.1, "certified_delta": 0.03}})
    assert floored is not None and (floored.delta, floored.min_delta, floored.certified_delta) == (0.1, 0.1, 0.03)
    assert manifest_margin({"margin": floored.to_dict()}) == floored
    for change, message in (
        ({"min_delta": 0.2}, r"margin.min_delta = 0.2 must be a finite number in \[0, delta = 0.1\]"),
        ({"certified_delta": 0.3}, r"margin.certified_delta = 0.3 must be a finite number in \[0, delta = 0.1\]"),
        ({"min_delta": "x"}, r"margin.min_delta = 'x' must be a finite number"),
    ):
        with pytest.raises(MarginError, match=message):
            manifest_margin({"margin": {**old, **change}})


def test_the_train_spec_s_floor_reaches_the_manifest(tmp_path):
    from orncbf.checkpoints.read import read_manifest
    from orncbf.training.run import fit

    reader = DatasetReader(cached_training_store())
    spec = parse_train_spec({**tiny_spec(), "epochs": 1, "calibration": {"epsilon": 0.05, "min_delta": 5.0}})
    result = fit(spec, reader, tmp_path / "run", progress=False)
    assert result.margin is not None and result.margin.delta == 5.0 and result.margin.min_delta == 5.0
    assert result.margin.certified_delta is not None and result.margin.certified_delta < 5.0
    _, manifest, _ = read_manifest(tmp_path / "run" / "best")
    assert manifest.margin == result.margin and manifest.delta == 5.0
