"""Configs: defaults, then YAML, then flags, including nested configs (the imitation reward)."""

import argparse

import pytest

from anima.config import add_config_flags, config_from_args, config_from_dict, config_to_dict
from anima.errors import ConfigError
from anima.imitate.config import ImitateConfig


def _parse(argv: list[str]) -> ImitateConfig:
    parser = argparse.ArgumentParser()
    add_config_flags(parser, ImitateConfig)
    return config_from_args(ImitateConfig, parser.parse_args(argv))


def test_reward_weights_are_reachable_from_flags_and_yaml(tmp_path):
    yaml_file = tmp_path / "run.yaml"
    yaml_file.write_text("rfc: explicit\nreward:\n  w_pose: 0.7\n  k_ee: 15\n")
    cfg = _parse(["--config", str(yaml_file), "--reward.k-ee", "30", "--reward.w-root-pos", "0.2"])
    assert cfg.rfc == "explicit"
    assert cfg.reward.w_pose == 0.7  # from YAML, kept when a flag overrides another reward key
    assert cfg.reward.k_ee == 30.0 and cfg.reward.w_root_pos == 0.2  # flags win over YAML
    assert cfg.env_config().reward == cfg.reward  # and the env gets them


def test_nested_config_round_trips_and_rejects_unknown_keys():
    cfg = config_from_dict(ImitateConfig, {"reward": {"w_ee": 0.4}})
    again = config_from_dict(ImitateConfig, config_to_dict(cfg))
    assert again == cfg and again.reward.w_ee == 0.4
    with pytest.raises(ConfigError, match="w_typo"):
        config_from_dict(ImitateConfig, {"reward": {"w_typo": 1.0}})
    with pytest.raises(ConfigError, match="mapping"):
        config_from_dict(ImitateConfig, {"reward": 3})
