"""Every reading's rule stated once (records.readings.coerce): Readings, readings files and --set agree."""
import pytest

from codesign.errors import DataError, InputError
from codesign.records.readings import Readings
from codesign.records.readings_file import check_reading, load_readings_file


@pytest.mark.parametrize("name,value,expected", [
    ("lambda_form", "khatib2", "one of ['khatib', 'as_printed']"),
    ("payload_in_effective_mass", "maybe", "true or false"),
    ("mechanical_efficiency", 0.0, "a number in (0, 1]"),
    ("mechanical_efficiency", float("inf"), "a number in (0, 1]"),
    ("clutch_mass_exponent", 11.0, "a number in [0, 10]"),
    ("clutch_mass_exponent", True, "a number in [0, 10]"),
    ("calibration_actuator_mass_scale", 0.0, "a number in (0, 10]"),
    ("structure_share", [], "a number in (0, 1] or a non-empty list"),
    ("structure_share", [0.5, 1.5], "a number in (0, 1] or a non-empty list"),
])
def test_one_rule_refuses_a_value_everywhere(tmp_path, name, value, expected):
    with pytest.raises(InputError, match=f"reading '{name}': expected " + expected.replace("(", r"\(")
                       .replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")):
        Readings(**{name: value})
    with pytest.raises(DataError) as exc:
        check_reading(name, value, tmp_path / "r.toml", f"readings.{name}")
    assert f"readings.{name}" in str(exc.value) and expected in str(exc.value)


def test_accepted_values_are_normalised_alike(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("[readings]\nstructure_share = [0.5, 1]\nmechanical_efficiency = 1\npayload_in_effective_mass = true\n")
    from_file = Readings().replace(**load_readings_file(f))
    direct = Readings(structure_share=[0.5, 1], mechanical_efficiency=1, payload_in_effective_mass="yes")
    assert from_file == direct
    assert direct.structure_share == (0.5, 1.0) and isinstance(direct.mechanical_efficiency, float)
    assert hash(direct) == hash(from_file)          # frozen and hashable: the share is a tuple
