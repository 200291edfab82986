"""Dotted-key overrides of the raw config, validated like file values, and --vary sampling (contract 5)."""

from __future__ import annotations

import math

import pytest

from snake_core.config import ConfigError, load_config
from snake_core.config.overrides import (
    OverrideError,
    Vary,
    describe,
    parse_override,
    parse_vary,
    sample_overrides,
)


def test_an_override_is_converted_and_validated_like_a_file_value() -> None:
    config = load_config(overrides={"sim.placement.jitter": "3 mm", "controllers.params.P+HC.gain": 0.5})
    assert config.sim.placement.jitter == pytest.approx(0.003)
    assert config.controllers.params["P+HC"]["gain"] == pytest.approx(0.5)
    assert load_config().sim.placement.jitter == pytest.approx(0.002)  # the files are untouched


def test_an_out_of_range_override_names_the_key_and_the_range() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"sim.placement.jitter": "9 m"})
    assert "sim.placement.jitter" in str(err.value) and "0.05" in str(err.value)


def test_a_misspelt_key_is_an_error_with_a_suggestion_not_ignored() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"sim.placement.jiter": "3 mm"})
    assert "jitter" in str(err.value)
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"simm.seed": 1})
    assert "sim" in str(err.value)


def test_a_list_entry_is_addressed_by_index() -> None:
    config = load_config(overrides={"sim.contact.solimp.0": 0.9})
    assert config.sim.contact.solimp[0] == pytest.approx(0.9)
    with pytest.raises(ConfigError):
        load_config(overrides={"sim.contact.solimp.7": 0.9})


def test_parse_override_reads_yaml_values() -> None:
    assert parse_override("sim.seed=4") == ("sim.seed", 4)
    assert parse_override("sim.placement.jitter=3 mm") == ("sim.placement.jitter", "3 mm")
    for bad in ("sim.seed", "=3", "sim.seed="):
        with pytest.raises(OverrideError):
            parse_override(bad)


def test_parse_vary_units_ranges_and_documented_ranges() -> None:
    assert parse_vary("sim.placement.jitter=1 mm:4 mm") == Vary("sim.placement.jitter", 1.0, 4.0, "mm")
    assert parse_vary("controllers.params.P+HC.gain=0.2:0.6") == Vary("controllers.params.P+HC.gain", 0.2, 0.6)
    assert parse_vary("sim.placement.drop", {"sim.placement.drop": "0 mm:2 mm"}).hi == 2.0
    for bad in ("sim.seed=1", "sim.seed=3:1", "sim.x=1 mm:2 m", "sim.x=a:b", "nodots=1:2"):
        with pytest.raises(OverrideError):
            parse_vary(bad)
    with pytest.raises(OverrideError) as err:
        parse_vary("sim.placement.dorp", {"sim.placement.drop": "0 mm:2 mm"})
    assert "sim.placement.drop" in str(err.value)


def test_samples_are_per_seed_in_range_and_the_same_everywhere() -> None:
    varies = [parse_vary("sim.placement.jitter=1 mm:4 mm"), parse_vary("controllers.params.P+HC.gain=0.2:0.6")]
    a = [sample_overrides(varies, seed) for seed in range(50)]
    assert a == [sample_overrides(varies, seed) for seed in range(50)]  # deterministic
    gains = [s["controllers.params.P+HC.gain"] for s in a]
    assert all(0.2 <= g <= 0.6 for g in gains) and len(set(gains)) == 50
    jitters = [float(s["sim.placement.jitter"].split()[0]) for s in a]
    assert all(1.0 <= j <= 4.0 for j in jitters)
    # each key has its own stream: the two draws of one seed are not the same fraction of their range
    assert not all(math.isclose((g - 0.2) / 0.4, (j - 1.0) / 3.0) for g, j in zip(gains, jitters, strict=True))
    config = load_config(overrides=a[0])
    assert config.sim.placement.jitter == pytest.approx(jitters[0] * 1e-3)
    assert describe({"b": 1, "a": 2}) == "a=2,b=1"


def test_grid_spans_the_range() -> None:
    v = parse_vary("controllers.params.P+HC.gain=0.2:0.6")
    assert v.grid(3) == pytest.approx([0.2, 0.4, 0.6])
    assert v.grid(1) == pytest.approx([0.4])


def test_every_documented_range_names_a_key_and_loads_at_both_ends() -> None:
    from snake_core.config.overrides import check_keys

    documented = load_config().sim.vary
    varies = [parse_vary(key, documented) for key in documented]
    check_keys(varies)  # raises ConfigError naming the key if a documented end is outside the schema's range
    assert all(v.lo < v.hi for v in varies)
