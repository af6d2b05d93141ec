from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hopper_core.errors import ConfigError
from hopper_core.params import SPEC, default_params_path, load_params


def _tree() -> dict:
    return yaml.safe_load(default_params_path().read_text())


def _write(tmp_path: Path, tree: dict) -> Path:
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(tree))
    return f


def test_packaged_file_is_complete_and_sums_to_prototype_mass() -> None:
    p = load_params()
    assert p.total_mass_kg == pytest.approx(1.3, abs=1e-6)
    assert set(p.source) == {s.key for s in SPEC}
    assert all(
        note.split(":")[0]
        in {
            "reconstructed",
            "fitted",
            "fitted (kinematics)",
            "derived",
            "paper",
            "assembly branch",
        }
        for note in p.source.values()
    )


def test_missing_key_names_key_and_unit(tmp_path: Path) -> None:
    tree = _tree()
    del tree["parameters"]["spring"]["stiffness"]
    with pytest.raises(ConfigError, match=r"'spring.stiffness' \(expected unit 'N/m'\) is missing"):
        load_params(_write(tmp_path, tree))


def test_wrong_unit_names_key_and_expected_unit(tmp_path: Path) -> None:
    tree = _tree()
    tree["parameters"]["shank"]["length"]["unit"] = "mm"
    with pytest.raises(ConfigError, match=r"'shank.length' \(expected unit 'm'\) has unit 'mm'"):
        load_params(_write(tmp_path, tree))


@pytest.mark.parametrize("value", ["abc", True, -1.0, float("nan")])
def test_bad_values_are_refused(tmp_path: Path, value: object) -> None:
    tree = _tree()
    tree["parameters"]["trunk"]["mass"]["value"] = value
    with pytest.raises(ConfigError, match=r"'trunk.mass' \(expected unit 'kg'\)"):
        load_params(_write(tmp_path, tree))


def test_unknown_key_and_missing_source_are_refused(tmp_path: Path) -> None:
    tree = _tree()
    tree["parameters"]["spring"]["colour"] = {"value": 1, "unit": "1", "source": "x"}
    with pytest.raises(ConfigError, match=r"unknown parameter key 'spring\.colour'"):
        load_params(_write(tmp_path, tree))
    tree = _tree()
    del tree["parameters"]["foot"]["mass"]["source"]
    with pytest.raises(ConfigError, match=r"'foot\.mass'.*no 'source'"):
        load_params(_write(tmp_path, tree))


def test_angles_are_converted_to_radians() -> None:
    p = load_params()
    tree = _tree()["parameters"]
    assert p.lock_rad == pytest.approx(
        tree["pawl"]["lock_angle"]["value"] * 3.141592653589793 / 180
    )


def test_charge_maps_onto_bar5_length() -> None:
    p = load_params()
    assert p.l5_for_charge(0.0) == p.l5_min_m
    assert p.l5_for_charge(1.0) == p.l5_max_m
    with pytest.raises(ConfigError):
        p.l5_for_charge(1.5)
