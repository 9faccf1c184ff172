"""Configuration and observation validation: every error names the field and the fix or the valid range."""

import numpy as np
import pytest

from policies import Observation
from policies.config import BaseConfig, PluginConfig, base_preset, plugin_preset
from policies.errors import ObservationError, PolicyConfigError


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("horizon", 0, r"BaseConfig.horizon must be an integer in \[1, 1024\]"),
        ("exec_steps", 30, r"BaseConfig.exec_steps must be an integer in \[1, 20\]"),
        ("obs_mode", "image", r"BaseConfig.obs_mode .* did you mean 'images'"),
        ("image_size", 30, r"image_size \(30\) must be a multiple of image_patch"),
        ("num_kv_heads", 3, r"num_heads \(4\) must be a multiple of num_kv_heads \(3\)"),
        ("expert_width", 63, r"expert_width must be even"),
        ("depth", 1.5, r"BaseConfig.depth must be an integer"),
    ],
)
def test_base_config_errors_name_the_field(field, value, match):
    with pytest.raises(PolicyConfigError, match=match):
        BaseConfig(**{field: value})


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"handover": 1.5}, r"PluginConfig.handover must be a number in \[0, 1\]"),
        ({"ablation": "no_mem"}, r"did you mean 'no_memory'"),
        ({"mamba_headdim": 48}, r"mamba_headdim \(48\) must divide"),
        ({"pae_layers": (0, 2)}, r"pae_layers must list pae_depth \(4\)"),
        ({"pae_depth": 2, "pae_layers": (2, 1)}, r"strictly increasing"),
        ({"mamba_layers": 0}, r"PluginConfig.mamba_layers must be an integer in \[1, 64\]"),
    ],
)
def test_plugin_config_errors_name_the_field(kw, match):
    with pytest.raises(PolicyConfigError, match=match):
        PluginConfig(**kw)


def test_source_layers_are_evenly_spaced_and_checked_against_the_base():
    assert PluginConfig(pae_depth=4).source_layers(18) == (0, 6, 11, 17)
    assert PluginConfig(pae_depth=4).source_layers(4) == (0, 1, 2, 3)
    assert PluginConfig(pae_depth=1).source_layers(6) == (5,)
    assert PluginConfig(pae_depth=2, pae_layers=(1, 4)).source_layers(6) == (1, 4)
    with pytest.raises(PolicyConfigError, match=r"pae_depth must be in \[1, 3\]"):
        PluginConfig(pae_depth=4).source_layers(3)
    with pytest.raises(PolicyConfigError, match=r"pae_layers must be in \[0, 5\]"):
        PluginConfig(pae_depth=2, pae_layers=(1, 6)).source_layers(6)


def test_paper_defaults_and_presets():
    cfg = PluginConfig()
    assert (cfg.handover, cfg.mamba_layers, cfg.pae_depth, cfg.ablation) == (0.4, 2, 4, "full")
    assert BaseConfig().horizon == 20 and BaseConfig().exec_steps == 10 and BaseConfig().num_steps == 10
    assert plugin_preset("pi05").mamba_width == 1024 and base_preset("pi05").depth == 18
    with pytest.raises(PolicyConfigError, match="did you mean 'small'"):
        base_preset("smal")
    with pytest.raises(PolicyConfigError, match="did you mean 'horizon'"):
        base_preset("toy", horizn=4)


def test_configs_round_trip_through_dicts():
    cfg = plugin_preset("toy", pae_depth=2, pae_layers=(0, 2))
    assert PluginConfig.from_dict(cfg.to_dict()) == cfg
    assert BaseConfig.from_dict(base_preset("toy").to_dict()) == base_preset("toy")


def obs(**kw):
    values = dict(state=np.zeros(7, np.float32), instruction="press")
    values.update(kw)
    return Observation(**values)


def test_valid_observations():
    o = obs(images={"head": np.zeros((8, 8, 3), np.uint8)}, objects=np.ones(3, np.float32))
    assert o.images["head"].shape == (8, 8, 3) and o.objects.shape == (3,)
    with pytest.raises(AttributeError):
        o.instruction = "other"  # frozen


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"state": np.zeros(7)}, r"Observation.state must be a float32 array .* fix: np.asarray"),
        ({"state": np.zeros(6, np.float32)}, r"Observation.state must have shape \(7,\)"),
        ({"state": np.full(7, np.nan, np.float32)}, r"Observation.state contains NaN"),
        ({"images": {"top": np.zeros((4, 4, 3), np.uint8)}}, r"camera 'top'; cameras are \('head', 'wrist'\)"),
        ({"images": {"head": np.zeros((4, 4, 3), np.float32)}}, r"images\['head'\] must be a uint8 array"),
        ({"images": {"wrist": np.zeros((4, 4), np.uint8)}}, r"images\['wrist'\] must be a uint8 array"),
        ({"objects": np.zeros((2, 3), np.float32)}, r"Observation.objects must be a float32 array"),
        ({"instruction": 3}, r"Observation.instruction must be a str"),
    ],
)
def test_invalid_observations_name_the_field(kw, match):
    with pytest.raises(ObservationError, match=match):
        obs(**kw)
