"""The [noise] variants shot-thermal, outliers and mismatch: defaults, parameters and errors."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from channel.noise import MismatchNoise, OutlierNoise, ShotThermalNoise
from coordinator.cli.main import main
from coordinator.scenario.errors import ScenarioError
from coordinator.scenario.model import load_scenario
from coordinator.scenario.schema import noise_model_fields


@pytest.fixture
def keskin_text(repo_root) -> str:
    return (repo_root / "scenarios" / "keskin2018.toml").read_text()


def _with_noise(tmp_path, keskin_text: str, table: str):
    start = keskin_text.index("\n[noise]\n") + 1
    end = keskin_text.index("\n[algorithm]") + 1
    path = tmp_path / "noise.toml"
    path.write_text(keskin_text[:start] + "[noise]\n" + table + "\n\n" + keskin_text[end:])
    return path


def test_shot_thermal_defaults_and_parameters(tmp_path, keskin_text):
    s = load_scenario(_with_noise(tmp_path, keskin_text, 'model = "shot-thermal"\nbandwidth_hz = 1e6\ni2 = 0.5'))
    model = s.noise_model()
    assert model == ShotThermalNoise(bandwidth_hz=1e6, i2=0.5)
    assert (model.responsivity_a_per_w, model.temperature_k, model.area_m2) == (0.54, 295.0, 1e-4)


def test_outliers_and_mismatch_build_their_models(tmp_path, keskin_text):
    out = load_scenario(_with_noise(tmp_path, keskin_text, 'model = "outliers"\nfraction = 0.25\nbias = "uniform"'))
    assert out.noise_model() == OutlierNoise(1.336e-8, fraction=0.25, bias_w=1e-7, bias="uniform")
    mis = load_scenario(_with_noise(tmp_path, keskin_text,
                                    'model = "mismatch"\nbase = "exponential"\nsigma_w = 2e-8\norder_fraction = -0.2'))
    model = mis.noise_model()
    assert isinstance(model, MismatchNoise) and model.base.name == "exponential"
    assert (model.order_fraction, model.power_fraction, model.perturbation) == (-0.2, 0.1, "random")
    assert_allclose(model.sigma_w(np.zeros(2)), 2e-8, rtol=0)


def test_noise_model_fields_lists_each_models_keys():
    assert "bandwidth_hz" in noise_model_fields("shot-thermal") and "sigma_w" not in noise_model_fields("shot-thermal")
    assert {"sigma_w", "fraction", "bias_w", "bias"} <= noise_model_fields("outliers")
    assert noise_model_fields("pink") == frozenset()


BAD_NOISE = {
    "fraction_above_one": ('model = "outliers"\nfraction = 1.5', "noise.fraction", "must be <= 1, got 1.5"),
    "negative_bias": ('model = "outliers"\nbias_w = -1e-8', "noise.bias_w", "must be > 0"),
    "unknown_bias": ('model = "outliers"\nbias = "pareto"', "noise.bias", "'exponential', 'uniform' or 'constant'"),
    "zero_bandwidth": ('model = "shot-thermal"\nbandwidth_hz = 0.0', "noise.bandwidth_hz", "must be > 0"),
    "nan_temperature": ('model = "shot-thermal"\ntemperature_k = nan', "noise.temperature_k", "finite"),
    "sigma_for_shot": ('model = "shot-thermal"\nsigma_w = 1e-8', "noise.sigma_w", "unknown key"),
    "string_gain": ('model = "shot-thermal"\nopen_loop_gain = "10"', "noise.open_loop_gain", "expected a number"),
    "power_fraction_minus_one": ('model = "mismatch"\npower_fraction = -1.0', "noise.power_fraction", "must be > -1"),
    "order_fraction_one": ('model = "mismatch"\norder_fraction = 1.0', "noise.order_fraction", "must be < 1"),
    "mismatch_base": ('model = "mismatch"\nbase = "outliers"', "noise.base", "'gaussian' or 'exponential'"),
    "perturbation": ('model = "mismatch"\nperturbation = "sometimes"', "noise.perturbation", "'random' or 'fixed'"),
    "typo_hint": ('model = "outliers"\nfracton = 0.1', "noise.fracton", "did you mean 'fraction'"),
    "unknown_model": ('model = "laser"', "noise", "unknown noise model 'laser'"),
}


@pytest.mark.parametrize("table, field, problem", BAD_NOISE.values(), ids=BAD_NOISE.keys())
def test_bad_noise_parameter_names_the_field(tmp_path, keskin_text, table, field, problem):
    path = _with_noise(tmp_path, keskin_text, table)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert (info.value.source, info.value.field) == (str(path), field)
    assert problem in info.value.problem


def test_bad_noise_parameter_exits_2_in_one_line(tmp_path, keskin_text, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # the message is one line; do not let the console wrap it
    path = _with_noise(tmp_path, keskin_text, 'model = "outliers"\nfraction = 1.5')
    assert main(["converge", str(path), "--noise", "outliers", "--trials", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {path}: noise.fraction: must be <= 1, got 1.5"
    assert not (tmp_path / "o").exists()
