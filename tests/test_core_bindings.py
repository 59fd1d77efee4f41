"""The private extension itself: misuse raises ValueError or TypeError, never a panic."""

import ast
from pathlib import Path

import numpy as np
import pytest
from cvae_dmp import DMPConfig, _core
from cvae_dmp.dynamics.config import core_config

CONFIG = core_config(DMPConfig())
FORCE = np.zeros((2, 100, 2))
ROWS = np.zeros((2, 2))
TANGENT = core_config(DMPConfig(n_dims=3))
FORCE_3, ROWS_3 = np.zeros((2, 100, 3)), np.zeros((2, 3))
QUATERNIONS = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
CASES = {
    "rollout with a flat force": lambda: _core.rollout(CONFIG, np.zeros(7), ROWS, ROWS),
    "rollout with int arrays": lambda: _core.rollout(CONFIG, FORCE.astype(int), ROWS, ROWS),
    "rollout with mixed dtypes": lambda: _core.rollout(CONFIG, FORCE, ROWS.astype("f4"), ROWS),
    "adjoint with a 0-d force": lambda: _core.rollout_adjoint(CONFIG, np.zeros(()), None, FORCE),
    "forcing with 1-d weights": lambda: _core.forcing(CONFIG, np.zeros(100), ROWS, ROWS),
    "fit with 2-d y": lambda: _core.fit_weights(CONFIG, np.zeros((100, 2)), 1e-8),
    "fit with negative regularization": lambda: _core.fit_weights(CONFIG, FORCE + 1, -1.0),
    "via with 2-d points": lambda: _core.via_point_distance(FORCE, np.zeros((3, 2))),
    "boxes of two shapes": lambda: _core.box_penetration(
        FORCE, np.zeros((1, 3, 2)), np.ones((1, 2, 2))
    ),
    "boxes wider than y": lambda: _core.box_penetration(
        FORCE, np.zeros((1, 3, 3)), np.ones((1, 3, 3))
    ),
    "step with float indices": lambda: _core.step(CONFIG, ROWS, ROWS, np.zeros(2), FORCE, ROWS),
    "step with too few indices": lambda: _core.step(
        CONFIG, ROWS, ROWS, np.zeros(1, dtype=np.uint64), FORCE, ROWS
    ),
    "non-contiguous input": lambda: _core.inverse_dynamics(CONFIG, FORCE[:, ::-1]),
    "negative count in a config": lambda: _core.Config(-1, 50, 100, 25, 6.25, 4, 1, 1, "none"),
    "unknown scaling": lambda: _core.Config(2, 50, 100, 25, 6.25, 4, 1, 1, "affine"),
    "orientations of a 2-d config": lambda: _core.orientation_rollout(
        CONFIG, "log", FORCE, QUATERNIONS, QUATERNIONS
    ),
    "unknown formulation": lambda: _core.orientation_rollout(
        TANGENT, "cayley", FORCE_3, QUATERNIONS, QUATERNIONS
    ),
    "3-vector quaternions": lambda: _core.orientation_rollout(
        TANGENT, "log", FORCE_3, QUATERNIONS[:, :3].copy(), QUATERNIONS
    ),
    "orientation adjoint with a short gradient": lambda: _core.orientation_rollout_adjoint(
        TANGENT, "ude", FORCE_3, QUATERNIONS, QUATERNIONS, None, None, FORCE_3
    ),
    "orientation step with float indices": lambda: _core.orientation_step(
        TANGENT, "ude", QUATERNIONS, ROWS_3, np.zeros(2), FORCE_3, QUATERNIONS
    ),
    "log map of zero quaternions": lambda: _core.orientation_log_map(
        np.zeros((2, 5, 4)), QUATERNIONS
    ),
}


@pytest.mark.parametrize("call", CASES.values(), ids=CASES.keys())
def test_misuse_raises_a_python_error(call):
    with pytest.raises((ValueError, TypeError)):
        call()


def test_the_stub_declares_exactly_the_extension() -> None:
    """``_core.pyi`` names every public function and class of the extension, and no more."""
    package = Path(_core.__file__).parent
    assert (package / "py.typed").is_file()
    tree = ast.parse((package / "_core.pyi").read_text())
    declared = {node.name for node in tree.body if isinstance(node, ast.FunctionDef | ast.ClassDef)}
    assert declared == {name for name in dir(_core) if not name.startswith("_")}
