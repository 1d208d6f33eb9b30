"""Generated grid scenarios: valid, k neighbours each, links that face both ways, reproducible."""

import pytest

from coordinator.cli.main import main
from coordinator.scenario.grid import grid_scenario, to_toml
from coordinator.scenario.model import load_scenario, scenario_from_dict


@pytest.mark.parametrize("units, k", [(2, 1), (20, 4), (100, 4)])
def test_grid_scenario_is_valid_with_k_cooperative_links_per_unit(units, k):
    sc = scenario_from_dict(grid_scenario(units, k=k), source="grid")
    net = sc.network()
    assert net.n_units == units
    coop_per_unit = [int(((net.link_rx_unit == j) & net.link_is_coop).sum()) for j in range(units)]
    ceiling_per_unit = [int(((net.link_rx_unit == j) & ~net.link_is_coop).sum()) for j in range(units)]
    assert coop_per_unit == [k] * units and min(ceiling_per_unit) >= 2


def test_grid_scenario_is_reproducible_and_seeded():
    assert grid_scenario(20, seed=3) == grid_scenario(20, seed=3) != grid_scenario(20, seed=4)


def test_grid_scenario_rejects_bad_sizes():
    with pytest.raises(ValueError, match="units"):
        grid_scenario(1)
    with pytest.raises(ValueError, match="k"):
        grid_scenario(5, k=5)


def test_generate_grid_cli_writes_a_loadable_toml(tmp_path):
    out = tmp_path / "g.toml"
    assert main(["generate", "grid", "--units", "12", "--k", "3", "--out", str(out)]) == 0
    sc = load_scenario(out)
    assert len(sc.unit_ids) == 12 and sc.algorithm.schedule == "synchronous"
    assert scenario_from_dict(grid_scenario(12, k=3), source="x").truth.tolist() == sc.truth.tolist()
    assert to_toml(grid_scenario(12, k=3)).count("[[units]]") == 12


def test_generate_grid_cli_bad_input_exits_2(tmp_path, capsys):
    assert main(["generate", "grid", "--units", "1", "--out", str(tmp_path / "x.toml")]) == 2
    assert "units" in capsys.readouterr().err
