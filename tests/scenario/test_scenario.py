"""Scenario loading and validation (docs/contracts.md, "Scenario keys")."""
import pytest

from palpate import load_scenario
from palpate.errors import ScenarioError
from palpate.scenario.schema import SCHEMA, parse_value, presets


def test_defaults_are_the_listing():
    sc = load_scenario("appendix-a")
    assert sc.simulation.sample_time == 1e-4 and sc.simulation.steps == 100000
    assert sc.simulation.log_every == 10
    assert (sc.plant.mass, sc.plant.force_constant) == (0.5, 33.0)
    assert (sc.controller.dob_cutoff, sc.controller.rfob_cutoff) == (600.0, 2000.0)
    assert (sc.environment.stiffness, sc.environment.damping, sc.environment.exponent) == (
        1e5, 1e4, 1.2)
    assert sc.estimator.stage1 == sc.estimator.stage2 == "standard"
    assert sc.contact.force_threshold == 0.1 and sc.contact.arm_time == 0.3


def test_model_dependent_defaults():
    sc = load_scenario("appendix-a", environment__model="kelvin-voigt")
    assert (sc.environment.stiffness, sc.environment.damping) == (1000.0, 100.0)


def test_presets_listed_and_loadable():
    names = presets()
    for required in ("appendix-a", "kv-7.4.1", "hc-7.4.2", "table-7.3"):
        assert required in names and names[required]
        load_scenario(required)
    hc = load_scenario("hc-7.4.2")
    assert (hc.environment.stiffness, hc.environment.damping, hc.environment.exponent) == (
        1e4, 1e3, 1.2)


def test_toml_round_trip(tmp_path):
    sc = load_scenario("kv-7.4.1", {"plant.encoder_resolution": 1e-7})
    f = tmp_path / "s.toml"
    f.write_text(sc.to_toml())
    back = load_scenario(f)
    assert back.to_dict() == sc.to_dict()


def test_toml_file_with_base(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('base = "hc-7.4.2"\n[environment]\nstiffness = 2e4\n')
    sc = load_scenario(f)
    assert sc.environment.stiffness == 2e4 and sc.environment.damping == 1e3


@pytest.mark.parametrize("overrides, fragment", [
    ({"plant.mas": 1.0}, "unknown key 'plant.mas'"),
    ({"plants.mass": 1.0}, "unknown section 'plants'"),
    ({"plant.mass": "heavy"}, "key 'plant.mass' must be a number"),
    ({"simulation.steps": 1.5}, "key 'simulation.steps' must be an integer"),
    ({"simulation.sample_time": 0.0}, "key 'simulation.sample_time' must be > 0"),
    ({"simulation.sample_time": -1e-4}, "key 'simulation.sample_time' must be > 0"),
    ({"environment.model": "maxwell"}, "key 'environment.model' must be one of"),
    ({"controller.pseudo_derivative": 1}, "must be true or false"),
    ({"estimator.stage1": "turbo"}, "appendix-basic, standard, fixed"),
])
def test_bad_keys_name_the_key(overrides, fragment):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("appendix-a", overrides)
    assert fragment in str(exc.value)
    assert "\n" not in str(exc.value)


def test_malformed_toml_names_the_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[plant\nmass = 1\n")
    with pytest.raises(ScenarioError, match="bad.toml: malformed TOML"):
        load_scenario(f)


def test_unknown_preset():
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        load_scenario("nope")


def test_parse_value():
    assert parse_value("1e3") == 1000.0
    assert parse_value("100000") == 100000
    assert parse_value("false") is False
    assert parse_value("kelvin-voigt") == "kelvin-voigt"
    assert parse_value('"quoted"') == "quoted"


def test_every_listing_constant_has_a_key():
    from palpate.simulation.reference import DEFINE_TO_KEY
    for key, _ in DEFINE_TO_KEY.values():
        section, name = key.split(".")
        assert name in SCHEMA[section]
