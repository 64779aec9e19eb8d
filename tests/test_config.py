"""Configuration files: discovery, validation (unknown keys name the key), per-glob overrides."""

from __future__ import annotations

import pytest

from outlinebake.config import find_config, glob_to_regex, load_config, parse_config
from outlinebake.core.check import CheckOptions, Severity
from outlinebake.errors import ConfigError


def test_defaults_come_from_the_dataclass():
    cfg = parse_config({})
    assert cfg.options("check") == CheckOptions()
    assert cfg.fail_on is Severity.ERROR


def test_found_upwards_and_pyproject_without_table_is_skipped(tmp_path, monkeypatch):
    (tmp_path / "outlinebake.toml").write_text('fail-on = "warning"\n')
    sub = tmp_path / "a" / "b"
    sub.mkdir(parents=True)
    (tmp_path / "a" / "pyproject.toml").write_text('[project]\nname = "x"\n')
    monkeypatch.chdir(sub)
    assert find_config() == tmp_path / "outlinebake.toml"
    assert load_config().fail_on is Severity.WARNING
    (tmp_path / "a" / "pyproject.toml").write_text('[tool.outlinebake]\nfail-on = "info"\n')
    assert find_config() == tmp_path / "a" / "pyproject.toml"
    assert load_config().fail_on is Severity.INFO


@pytest.mark.parametrize(
    "data,key",
    [
        ({"fial-on": "error"}, "fial-on"),
        ({"check": {"weld-tol": 1}}, "weld-tol"),
        ({"rules": {"OB999": "off"}}, "OB999"),
        ({"overrides": [{"paths": ["a/**"], "klass": "room"}]}, "klass"),
        ({"overrides": [{"paths": ["a/**"], "check": {"nope": 1}}]}, "nope"),
        ({"check": {"mesh-class": "room"}}, "mesh-class"),
    ],
)
def test_unknown_keys_are_errors_that_name_the_key(data, key):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        parse_config(data)


@pytest.mark.parametrize(
    "data,fragment",
    [
        ({"fail-on": "fatal"}, "severity must be"),
        ({"check": {"weld-tolerance": "small"}}, "must be float"),
        ({"check": {"self-intersections": 1}}, "must be bool"),
        ({"overrides": [{"paths": ["a"], "class": "cave"}]}, "'class' must be one of"),
        ({"overrides": [{"class": "room"}]}, "'paths' must be"),
        ({"rules": {"OB001": "loud"}}, "severity must be"),
    ],
)
def test_bad_values_are_errors(data, fragment):
    with pytest.raises(ConfigError, match=fragment):
        parse_config(data)


def test_invalid_toml_is_a_config_error(tmp_path):
    p = tmp_path / "outlinebake.toml"
    p.write_text("[check\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(p)


def test_overrides_apply_per_glob_and_later_ones_win(tmp_path):
    cfg = parse_config(
        {
            "rules": {"OB012": "off"},
            "overrides": [
                {"paths": ["levels/**"], "class": "room", "rules": {"OB006": "error"}},
                {
                    "paths": ["levels/outdoor/*.glb"],
                    "class": "object",
                    "check": {"max-locations": 2},
                },
                {"paths": "decals/**", "class": "open"},
            ],
        },
        tmp_path / "outlinebake.toml",
    )
    hall = cfg.check_options_for(tmp_path / "levels" / "castle" / "hall.glb")
    assert hall.mesh_class == "room" and hall.severity_of("OB006") is Severity.ERROR
    assert hall.severity_of("OB012") is Severity.OFF
    yard = cfg.check_options_for(tmp_path / "levels" / "outdoor" / "yard.glb")
    assert yard.mesh_class == "object" and yard.max_locations == 2
    assert cfg.check_options_for(tmp_path / "decals" / "a" / "b.glb").mesh_class == "open"
    assert cfg.check_options_for(tmp_path / "props" / "crate.glb").mesh_class == "object"


@pytest.mark.parametrize(
    "pattern,path,hit",
    [
        ("rooms/**", "rooms/a/b.glb", True),
        ("rooms/**", "rooms.glb", False),
        ("**/*.usd", "a/b/c.usd", True),
        ("**/*.usd", "c.usd", True),
        ("*.glb", "a/b.glb", False),
        ("a/?.glb", "a/b.glb", True),
        ("a/[x].glb", "a/[x].glb", True),
    ],
)
def test_glob_semantics(pattern, path, hit):
    assert bool(glob_to_regex((pattern,)).match(path)) is hit
