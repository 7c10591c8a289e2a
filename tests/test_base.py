"""footnav.base: parameter objects and optional nested-algorithm settings."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from footnav.base import Algorithm, as_parameter_object
from footnav.errors import ConfigError


@dataclass
class _Knob(Algorithm):
    name = "knob"
    gain: float = 1.0
    steps: int = 3


def test_as_parameter_object_accepts_what_a_user_may_give():
    assert as_parameter_object(None, _Knob, "est", "knob") is None
    assert as_parameter_object(False, _Knob, "est", "knob") is None
    assert as_parameter_object(True, _Knob, "est", "knob") == _Knob()
    given = _Knob(gain=2.0)
    assert as_parameter_object(given, _Knob, "est", "knob") is given
    # a get_params round trip carries the name, which is ignored
    assert as_parameter_object({"name": "knob", "gain": 0.5}, _Knob, "est", "knob") == _Knob(gain=0.5)


def test_as_parameter_object_names_the_owner_setting_and_known_parameters():
    with pytest.raises(ConfigError, match=r"est: knob takes \['gain', 'steps'\], got \['gian'\]"):
        as_parameter_object({"gian": 2.0}, _Knob, "est", "knob")
    with pytest.raises(ConfigError, match="est: knob must be true, false, a dict of settings or a _Knob, got 'yes'"):
        as_parameter_object("yes", _Knob, "est", "knob")


@dataclass
class _Mixed(Algorithm):
    name = "mixed"
    sigma: float = 0.1
    limit: float | str | None = "auto"
    cap: int | None = None
    flag: bool = False


@pytest.mark.parametrize("key, value, message", [
    ("gain", "abc", "knob: gain must be a number, got 'abc'"),
    ("gain", "", "knob: gain must be a number, got ''"),
    ("gain", True, "knob: gain must be a number, got True"),
    ("gain", [1.0], "knob: gain must be a number"),
    ("gain", float("nan"), "knob: gain must be a number of magnitude at most 1e\\+15, got nan"),
    ("gain", 1e308, "magnitude at most"),
    ("gain", None, "knob: gain must be a number, got None"),
    ("steps", 2.5, "knob: steps must be an integer, got 2.5"),
    ("steps", "nan", "knob: steps must be an integer, got 'nan'"),
])
def test_numeric_settings_refuse_what_is_not_a_finite_number(key, value, message):
    with pytest.raises(ConfigError, match=message):
        _Knob().set_params(**{key: value})


def test_numeric_settings_keep_what_their_annotation_allows():
    k = _Knob().set_params(gain=3, steps=4.0)
    assert k.gain == 3 and k.steps == 4 and isinstance(k.steps, int)
    m = _Mixed().set_params(limit="other text", cap=None, sigma=-2.0)  # text and signs: the algorithm's own checks
    assert (m.limit, m.cap, m.sigma) == ("other text", None, -2.0)
    assert _Mixed().set_params(limit=None, flag="yes").flag is True
    with pytest.raises(ConfigError, match="mixed: cap must be an integer, got 'x'"):
        _Mixed().set_params(cap="x")
