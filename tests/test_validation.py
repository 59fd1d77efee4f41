"""Bad input raises ValueError (shape, value) or TypeError/ValueError (dtype) naming it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from api_cases import ARGS, CFG, as_kind, call, valid_arrays
from cvae_dmp import DMPConfig, fit_weights, rollout, step
from helpers import random_walk, smooth


def _with_nan(a):
    a = a.copy()
    a.flat[0] = np.nan
    return a


def _with_inf(a):
    a = a.copy()
    a.flat[-1] = -np.inf
    return a


def _wrong_dims(a, axes):
    i = axes.index("d") - len(axes)
    return np.take(a, [0], axis=i)  # d = 1 instead of 2


def _batch(a, axes):
    return np.stack([a, a]) if axes[0] == "M" else a[:2]  # 2 trajectories instead of 3


#: Functions of trajectories of any length and width (not the configuration's).
FREE_LENGTH = ("via_point_distance", "box_penetration")

# mutation -> (which arguments it applies to, how it corrupts one, expected exception)
SHAPE, DTYPE = ValueError, (TypeError, ValueError)
MUTATIONS = {
    "rank_up": (lambda name, arg, axes: True, lambda a, axes: a[None], SHAPE),
    "rank_0d": (  # a scalar step index k is documented to broadcast over the batch
        lambda name, arg, axes: arg != "k",
        lambda a, axes: np.asarray(a.flat[0]),
        SHAPE,
    ),
    "batch": (
        lambda name, arg, axes: ("B" in axes or axes[0] == "M") and arg != next(iter(ARGS[name])),
        _batch,
        SHAPE,
    ),
    "dims": (
        lambda name, arg, axes: "d" in axes and not (name in FREE_LENGTH and arg == "y"),
        _wrong_dims,
        SHAPE,
    ),
    "basis": (lambda name, arg, axes: "N" in axes, lambda a, axes: a[..., :-1], SHAPE),
    "steps": (  # L != config.n_steps
        lambda name, arg, axes: "L" in axes and name not in FREE_LENGTH,
        lambda a, axes: a[:, :-1],
        SHAPE,
    ),
    "one_step": (  # a box's depth is defined for a single sample too
        lambda name, arg, axes: "L" in axes and name != "box_penetration",
        lambda a, axes: a[:, :1],
        SHAPE,
    ),
    "nan": (lambda name, arg, axes: arg != "k", lambda a, axes: _with_nan(a), SHAPE),
    "inf": (lambda name, arg, axes: arg != "k", lambda a, axes: _with_inf(a), SHAPE),
    "int64": (lambda name, arg, axes: arg != "k", lambda a, axes: a.astype(np.int64), DTYPE),
    "complex": (lambda name, arg, axes: arg != "k", lambda a, axes: a.astype(complex), DTYPE),
    "float16": (lambda name, arg, axes: arg != "k", lambda a, axes: a.astype(np.float16), DTYPE),
    "bool": (lambda name, arg, axes: True, lambda a, axes: a > 0, DTYPE),
    "float_k": (lambda name, arg, axes: arg == "k", lambda a, axes: a.astype(float), DTYPE),
    "negative_k": (lambda name, arg, axes: arg == "k", lambda a, axes: a - 1, SHAPE),
}
CASES = [
    (name, arg, mutation)
    for name, args in ARGS.items()
    for arg, axes in args.items()
    for mutation, (applies, _, _) in MUTATIONS.items()
    if applies(name, arg, axes)
]


@pytest.mark.parametrize("kind", ["numpy", "torch"])
@pytest.mark.parametrize(("name", "arg", "mutation"), CASES, ids=["-".join(c) for c in CASES])
def test_bad_argument_raises_naming_it(name, arg, mutation, kind):
    _, corrupt, exception = MUTATIONS[mutation]
    arrays = valid_arrays(name)
    arrays[arg] = corrupt(arrays[arg], ARGS[name][arg])
    with pytest.raises(exception, match=rf"\b{arg}\b"):
        call(name, {k: as_kind(v, kind) for k, v in arrays.items()})


@pytest.mark.parametrize("value", [-1.0, np.nan, np.inf])
def test_fit_weights_bad_regularization(value):
    with pytest.raises(ValueError, match=r"\bregularization\b"):
        fit_weights(valid_arrays("fit_weights")["y"], CFG, regularization=value)


def test_step_negative_n_steps():
    a = valid_arrays("step")
    with pytest.raises(ValueError, match=r"\bn_steps\b"):
        step(a["y"], a["z"], a["k"], a["force"], a["goal"], CFG, n_steps=-1)


@pytest.mark.parametrize("config", [None, "similarity", {"n_dims": 2}])
def test_config_of_the_wrong_type(config):
    a = valid_arrays("rollout")
    with pytest.raises((TypeError, ValueError), match=r"\bconfig\b"):
        rollout(a["force"], a["y0"], a["goal"], config)


@pytest.mark.parametrize("kind", ["numpy", "torch"])
@pytest.mark.parametrize(
    ("scaling", "closed"), [("paper", [0]), ("paper", [0, 1]), ("similarity", [0, 1])]
)
def test_fit_weights_singular_frame(kind, scaling, closed):
    """g == y0 in a dimension ("paper") or everywhere ("similarity") cannot be fitted."""
    cfg = DMPConfig(scaling=scaling)
    y = smooth(np.random.default_rng(0), 3, cfg.n_steps, 2)
    y[1] = smooth(np.random.default_rng(1), 1, cfg.n_steps, 2, closed_dims=closed)[0]
    with pytest.raises(ValueError):
        fit_weights(as_kind(y, kind), cfg)


def test_mixed_dtypes_and_kinds_do_not_crash():
    """Unspecified combinations either work or raise ValueError/TypeError."""
    a = valid_arrays("rollout")
    mixes = [
        (a["force"].astype(np.float32), a["y0"], a["goal"]),
        (torch.from_numpy(a["force"]), a["y0"], a["goal"]),
        (a["force"], torch.from_numpy(a["y0"]).float(), a["goal"]),
    ]
    for force, y0, goal in mixes:
        try:
            y = rollout(force, y0, goal, CFG)
        except (TypeError, ValueError):
            continue
        assert np.all(np.isfinite(np.asarray(y, dtype=np.float64)))


def test_huge_values_are_not_an_error():
    """Finite but large inputs are valid (only NaN/inf are rejected)."""
    y = random_walk(np.random.default_rng(2), 2, CFG.n_steps, 2) * 1e6
    assert np.all(np.isfinite(rollout(y * 1e3, y[:, 0], y[:, -1], CFG)))
