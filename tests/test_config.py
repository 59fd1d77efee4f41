"""DMPConfig: defaults, validation and the phase / basis properties against the reference."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import reference as ref
from cvae_dmp import DMPConfig
from helpers import CONFIGS, assert_close, config_id


def test_defaults():
    cfg = DMPConfig()
    fields = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
    assert fields == {
        "n_dims": 2,
        "n_basis": 50,
        "n_steps": 100,
        "alpha_z": 25.0,
        "beta_z": 6.25,
        "alpha_x": 4.0,
        "tau": 1.0,
        "run_time": 1.0,
        "scaling": "similarity",
        "spatial_dims": 2,
    }


def test_beta_z_defaults_to_a_quarter_of_alpha_z_and_is_kept_when_given():
    assert DMPConfig(alpha_z=40.0).beta_z == 10.0
    assert DMPConfig(alpha_z=40.0, beta_z=3.0).beta_z == 3.0


def test_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DMPConfig().n_steps = 3


@pytest.mark.parametrize("kw", CONFIGS, ids=config_id)
def test_properties_match_reference(kw):
    cfg, p = DMPConfig(**kw), ref.Params(**kw)
    assert cfg.dt == pytest.approx(p.run_time / (p.n_steps - 1), rel=1e-15)
    for name, shape in [
        ("phase", (p.n_steps,)),
        ("centres", (p.n_basis,)),
        ("widths", (p.n_basis,)),
    ]:
        value = getattr(cfg, name)
        assert isinstance(value, np.ndarray) and value.shape == shape, name
        assert_close(value, getattr(ref, name)(p), 1e-12)
    phi = cfg.basis
    assert isinstance(phi, np.ndarray) and phi.shape == (p.n_steps, p.n_basis)
    assert_close(phi, ref.basis(p), 1e-12)
    assert_close(phi.sum(axis=1), np.ones(p.n_steps), 1e-13)
    assert np.all(phi >= 0)


INVALID = [
    ("n_dims", 0),
    ("n_dims", -1),
    ("n_basis", 0),
    ("n_basis", 1),  # widths need two centres (docs/dynamics.md)
    ("n_steps", 1),
    ("n_steps", 0),
    ("alpha_z", math.nan),
    ("alpha_z", math.inf),
    ("alpha_z", -1.0),
    ("beta_z", math.nan),
    ("beta_z", -1.0),
    ("alpha_x", math.nan),
    ("alpha_x", 0.0),
    ("alpha_x", -1.0),
    ("tau", 0.0),
    ("tau", -1.0),
    ("tau", math.nan),
    ("tau", math.inf),
    ("run_time", 0.0),
    ("run_time", -1.0),
    ("run_time", math.nan),
    ("run_time", math.inf),
    ("scaling", "foo"),
    ("spatial_dims", 0),
    ("spatial_dims", 3),  # more than n_dims = 2
]


@pytest.mark.parametrize(("field", "value"), INVALID, ids=lambda v: repr(v))
def test_invalid_field_raises_naming_it(field, value):
    with pytest.raises(ValueError, match=rf"\b{field}\b"):
        DMPConfig(**{field: value})


@pytest.mark.parametrize("field", ["n_dims", "n_basis", "n_steps"])
def test_non_integer_size_raises_naming_it(field):
    with pytest.raises((ValueError, TypeError), match=rf"\b{field}\b"):
        DMPConfig(**{field: 2.5})


def test_the_spatial_group_defaults_to_at_most_three_dimensions():
    assert DMPConfig(n_dims=1).spatial_dims == 1
    assert DMPConfig(n_dims=4).spatial_dims == 3
    assert DMPConfig(n_dims=7, scaling="upright").spatial_dims == 3
    for scaling in ["none", "paper"]:
        assert DMPConfig(n_dims=5, scaling=scaling).spatial_dims == 5


def test_geometric_frames_need_a_group_they_are_defined_on():
    with pytest.raises(ValueError, match=r"\bscaling\b"):
        DMPConfig(n_dims=4, spatial_dims=4, scaling="similarity")
    for n_dims, spatial in [(2, 2), (4, 2)]:
        with pytest.raises(ValueError, match=r"\bscaling\b"):
            DMPConfig(n_dims=n_dims, spatial_dims=spatial, scaling="upright")
    assert DMPConfig(n_dims=4, spatial_dims=4, scaling="paper").spatial_dims == 4
