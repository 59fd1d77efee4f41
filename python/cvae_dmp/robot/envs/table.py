"""Goal-conditioned table-top environments in PyBullet: reach, push, pick-and-place, and
reach and pick-and-place past an obstacle.

A Franka Panda from ``pybullet_data`` (the paper's Baxter is not shipped there) stands at
``(-0.6, 0, 0)`` next to a table whose top is the plane ``z = 0``; a 4 cm cube lies on it.
The interface follows gym's Fetch tasks: dict observations ``observation`` /
``achieved_goal`` / ``desired_goal``, a vectorised :meth:`TableEnv.compute_reward` and an
``is_success`` entry in ``info``. The action is the end-effector displacement (``x, y, z``,
times ``ACTION_SCALE`` metres), plus the change of the finger opening where the gripper is
free; the hand points down and the joints follow damped inverse kinematics, with
``N_SUBSTEPS`` physics steps of ``TIMESTEP`` seconds per action. Everything runs headless
(``pybullet.DIRECT``), one physics server per environment, deterministic for a seed.

The observation is laid out as in panda-gym: end-effector position and velocity, the finger
width (where the gripper is free), then the cube's position, orientation (Euler angles),
linear and angular velocity.

The physics match panda-gym's: a 1 kg cube, lateral friction 0.5 (PyBullet's default) on
the cube and the table, so 0.25 between them (Bullet multiplies the two), 1.0 on the
fingers. :meth:`TableEnv.reset` restores the physics state saved when the scene was built
(contacts and solver caches included), so an episode does not depend on what ran before.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pybullet
import pybullet_data
from gymnasium import spaces
from pybullet_utils.bullet_client import BulletClient

from cvae_dmp.robot.workspace import PANDA_HAND, meeting_box

__all__ = [
    "ACTION_SCALE",
    "BLOCK_HALF",
    "CUBE_HALF",
    "CUBE_MASS",
    "FINGER_DEPTH",
    "OBSTACLE_COLOUR",
    "WALL_HALF",
    "ObstacleScene",
    "PickPlaceEnv",
    "PickPlaceObstacleEnv",
    "PickPlaceRotateEnv",
    "PickPlaceWallEnv",
    "PushEnv",
    "ReachEnv",
    "ReachObstacleEnv",
    "TableEnv",
    "box_across",
    "box_body",
]

#: The obstacle boxes' colour (RGBA).
OBSTACLE_COLOUR = (0.5, 0.5, 0.9, 1.0)
#: (m) How far the hand at either end of an obstacle scene's path stays from its box.
HAND_CLEAR = 0.02
#: Draws of an obstacle scene's box at most, until the hand at the path's ends clears it.
BOX_DRAWS = 100

TIMESTEP = 1.0 / 500.0
N_SUBSTEPS = 20
ACTION_SCALE = 0.05
CUBE_HALF = 0.02
FINGER_DEPTH = 0.011  # the finger tips lie this far below the grasp target point
CUBE_MASS = 1.0  # kg, as panda-gym's
FRICTION = 0.5  # lateral friction of the cube and the table (PyBullet's default, panda-gym's)
FINGER_FRICTION = 1.0
MAX_STEPS = 50  # ticks per episode, every task (as panda-gym)
_EE_LINK = 11
_ARM = (0, 1, 2, 3, 4, 5, 6)
_FINGERS = (9, 10)
_NEUTRAL = (0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79)
_FORCES = (87.0, 87.0, 87.0, 87.0, 12.0, 120.0, 120.0)
_DOWN = (1.0, 0.0, 0.0, 0.0)  # quaternion (x, y, z, w): the hand points down
_BASE = (-0.6, 0.0, 0.0)
_RANGE = 0.15  # cube and goal xy in [-_RANGE, _RANGE]^2
#: The hand's turn per unit of the action and tick (rad), where the action turns it.
YAW_SCALE = 0.2
#: The hand's heading stays within this of its neutral one (rad): the last joint's range.
HAND_YAW_RANGE = 2.5
#: Half extents (m) of PickPlaceRotateEnv's block: 8 x 4 x 4 cm.
BLOCK_HALF = (0.04, 0.02, 0.02)
#: Half the wall's length (along x), thickness and height (m), of PickPlaceWallEnv.
WALL_HALF = (0.2, 0.01, 0.03)
_TOUCH = np.array([0.0, 0.0, CUBE_HALF + FINGER_DEPTH])  # cube centre -> reach goal


class TableEnv(gym.Env):
    """The shared scene: robot, table, cube and a goal marker.

    Parameters
    ----------
    render_mode : {"rgb_array"}, optional
        ``render()`` returns an ``(H, W, 3)`` uint8 image from the TinyRenderer.
    distance_threshold : float
        Success when ``|achieved_goal - desired_goal| < distance_threshold``.
    block_gripper : bool
        Keep the fingers closed and leave the gripper out of the action.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 1.0 / (TIMESTEP * N_SUBSTEPS),
    }
    #: Half extents of the object (m): the 4 cm cube.
    OBJECT_HALF: ClassVar[tuple[float, float, float]] = (CUBE_HALF, CUBE_HALF, CUBE_HALF)
    #: Whether the action turns the hand about the vertical (a fifth component).
    TURNS_HAND: ClassVar[bool] = False

    def __init__(
        self,
        render_mode: str | None = None,
        distance_threshold: float = 0.05,
        block_gripper: bool = True,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.distance_threshold = float(distance_threshold)
        self.block_gripper = bool(block_gripper)
        self.sim = BulletClient(connection_mode=pybullet.DIRECT)
        self.sim.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.sim.setTimeStep(TIMESTEP)
        self.sim.setGravity(0.0, 0.0, -9.81)
        self.table = self.sim.loadURDF("plane.urdf")
        self.robot = self.sim.loadURDF("franka_panda/panda.urdf", _BASE, useFixedBase=True)
        self.sim.changeDynamics(self.table, -1, lateralFriction=FRICTION)
        for finger in _FINGERS:
            self.sim.changeDynamics(
                self.robot, finger, lateralFriction=FINGER_FRICTION, spinningFriction=0.001
            )
        self.cube = box_body(
            self.sim,
            self.OBJECT_HALF,
            [0.0, 0.0, self.OBJECT_HALF[2]],
            [0.1, 0.8, 0.1, 1.0],
            CUBE_MASS,
        )
        self.sim.changeDynamics(self.cube, -1, lateralFriction=FRICTION)
        ghost = self.sim.createVisualShape(
            pybullet.GEOM_SPHERE, radius=0.015, rgbaColor=[0.9, 0.1, 0.1, 0.5]
        )
        self.marker = self.sim.createMultiBody(0.0, -1, ghost, [0.0, 0.0, 0.5])
        self._add_bodies()
        n_action = (3 if self.block_gripper else 4) + int(self.TURNS_HAND)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_action,), dtype=np.float32)
        self.goal = np.zeros(3)
        self.hand_yaw = 0.0  # the hand's commanded heading about the vertical (rad)
        self._built = self.sim.saveState()
        obs = self._obs()
        self.observation_space = spaces.Dict(
            {
                key: spaces.Box(-10.0, 10.0, shape=value.shape, dtype=np.float32)
                for key, value in obs.items()
            }
        )

    def _add_bodies(self) -> None:
        """Add a task's own bodies to the scene before its state is saved (none here)."""

    # ----------------------------------------------------------------- the robot

    def ee_position(self) -> np.ndarray:
        """End-effector (grasp target) position, shape (3,)."""
        return np.array(self.sim.getLinkState(self.robot, _EE_LINK)[0])

    def finger_width(self) -> float:
        """Distance between the fingers (m)."""
        return float(sum(self.sim.getJointState(self.robot, f)[0] for f in _FINGERS))

    def _drive(self, target: np.ndarray, width: float) -> None:
        down = _DOWN
        if self.TURNS_HAND:
            down = self.sim.getQuaternionFromEuler([np.pi, 0.0, self.hand_yaw])
        angles = self.sim.calculateInverseKinematics(
            self.robot,
            _EE_LINK,
            target,
            down,
            jointDamping=[0.01] * 9,
            maxNumIterations=50,
            residualThreshold=1e-5,
        )[: len(_ARM)]
        self.sim.setJointMotorControlArray(
            self.robot,
            _ARM,
            pybullet.POSITION_CONTROL,
            targetPositions=angles,
            forces=_FORCES,
        )
        self.sim.setJointMotorControlArray(
            self.robot,
            _FINGERS,
            pybullet.POSITION_CONTROL,
            targetPositions=[width / 2.0] * 2,
            forces=[170.0, 170.0],
        )

    # ---------------------------------------------------------------- gym interface

    def _obs(self) -> dict[str, np.ndarray]:
        link = self.sim.getLinkState(self.robot, _EE_LINK, computeLinkVelocity=1)
        robot = [link[0], link[6]] + ([] if self.block_gripper else [[self.finger_width()]])
        cube, orientation = self.sim.getBasePositionAndOrientation(self.cube)
        velocity, spin = self.sim.getBaseVelocity(self.cube)
        rotation = self.sim.getEulerFromQuaternion(orientation)
        observation = np.concatenate([*robot, cube, rotation, velocity, spin])
        return {
            "observation": observation.astype(np.float32),
            "achieved_goal": self._achieved().astype(np.float32),
            "desired_goal": self._desired().astype(np.float32),
        }

    def cube_position(self) -> np.ndarray:
        """Centre of the cube, shape (3,)."""
        return np.array(self.sim.getBasePositionAndOrientation(self.cube)[0])

    def _achieved(self) -> np.ndarray:
        return self.cube_position()

    def _desired(self) -> np.ndarray:
        return self.goal.copy()

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        """Cube and goal positions (3,) for a new episode, from ``self.np_random``."""
        raise NotImplementedError

    def _marker_position(self) -> np.ndarray:
        """Where the goal marker is drawn (3,): the desired goal."""
        return self._desired()

    def _object_orientation(self) -> tuple[float, float, float, float]:
        """The object's orientation at reset (x, y, z, w): upright, unturned."""
        return (0.0, 0.0, 0.0, 1.0)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Restore the freshly built scene, put the arm in its neutral pose and draw the cube
        and the goal (seeded)."""
        super().reset(seed=seed)
        self.sim.restoreState(self._built)
        for joint, angle in zip(_ARM, _NEUTRAL, strict=True):
            self.sim.resetJointState(self.robot, joint, angle)
        for finger in _FINGERS:
            self.sim.resetJointState(self.robot, finger, 0.0 if self.block_gripper else 0.04)
        self.hand_yaw = 0.0
        cube, self.goal = self._sample_scene()
        self.sim.resetBasePositionAndOrientation(self.cube, cube, self._object_orientation())
        self.sim.resetBaseVelocity(self.cube, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        self.sim.resetBasePositionAndOrientation(self.marker, self._marker_position(), [0, 0, 0, 1])
        self._drive(self.ee_position(), 0.0 if self.block_gripper else 0.08)
        obs = self._obs()
        return obs, {"is_success": self._success(obs)}

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move the end effector by ``ACTION_SCALE * action[:3]`` (clipped to [-1, 1]).

        The episode terminates on success, as in panda-gym.
        """
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if action.shape != self.action_space.shape:
            raise ValueError(
                f"action: expected shape {self.action_space.shape}, got {action.shape}"
            )
        target = self.ee_position() + ACTION_SCALE * action[:3]
        target[2] = max(target[2], 0.0)
        width = (
            0.0 if self.block_gripper else np.clip(self.finger_width() + 0.2 * action[3], 0, 0.08)
        )
        if self.TURNS_HAND:
            turned = self.hand_yaw + YAW_SCALE * float(action[-1])
            self.hand_yaw = float(np.clip(turned, -HAND_YAW_RANGE, HAND_YAW_RANGE))
        self._drive(target, width)
        for _ in range(N_SUBSTEPS):
            self.sim.stepSimulation()
        obs = self._obs()
        if self._tracks_cube():
            self.sim.resetBasePositionAndOrientation(
                self.marker, self._marker_position(), [0, 0, 0, 1]
            )
        success = self._success(obs)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], {}))
        return obs, reward, success, False, {"is_success": success}

    def _tracks_cube(self) -> bool:
        return False

    def _success(self, obs: dict[str, np.ndarray]) -> bool:
        return bool(self.is_success(obs["achieved_goal"], obs["desired_goal"]))

    def is_success(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """Whether each achieved goal lies within ``distance_threshold`` of its desired goal.

        Parameters
        ----------
        achieved_goal, desired_goal : ndarray, shape (3,) or (B, 3)

        Returns
        -------
        ndarray of bool, shape () or (B,)
        """
        distance = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return np.asarray(distance < self.distance_threshold)

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """Sparse reward: 0 on success, -1 otherwise (vectorised as in Fetch).

        Parameters
        ----------
        achieved_goal, desired_goal : ndarray, shape (3,) or (B, 3)
        info : Any
            Unused (the gymnasium-robotics signature).

        Returns
        -------
        ndarray of float32, shape () or (B,)
        """
        return self.is_success(achieved_goal, desired_goal).astype(np.float32) - 1.0

    def render(self) -> np.ndarray | None:
        """An ``(H, W, 3)`` uint8 TinyRenderer image, or None without ``rgb_array``."""
        if self.render_mode != "rgb_array":
            return None
        width, height = 320, 240
        view = self.sim.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[-0.1, 0.0, 0.0],
            distance=0.9,
            yaw=60,
            pitch=-35,
            roll=0,
            upAxisIndex=2,
        )
        proj = self.sim.computeProjectionMatrixFOV(60, width / height, 0.05, 5.0)
        image = self.sim.getCameraImage(
            width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER
        )[2]
        return np.reshape(np.asarray(image, dtype=np.uint8), (height, width, 4))[:, :, :3]

    def close(self) -> None:
        """Disconnect the physics server."""
        if self.sim is not None:
            self.sim.disconnect()
            self.sim = None

    def _draw_xy(self) -> np.ndarray:
        """A point of the table area ``[-_RANGE, _RANGE]^2``, shape (2,)."""
        return self.np_random.uniform(-_RANGE, _RANGE, size=2)

    def _cube_and_goal(self) -> tuple[np.ndarray, np.ndarray]:
        """A cube on the table and a goal on it at least ``2 * distance_threshold`` away."""
        cube = self._draw_xy()
        goal = self._draw_xy()
        while np.linalg.norm(goal - cube) < 2 * self.distance_threshold:
            goal = self._draw_xy()
        return np.append(cube, CUBE_HALF), np.append(goal, CUBE_HALF)


class ReachEnv(TableEnv):
    """Touch the top of the cube with the finger tips.

    ``achieved_goal`` is the end-effector position, ``desired_goal`` the point above the
    centre of the cube's top face where the closed finger tips rest on it (it follows the
    cube if the cube is nudged). Success within 0.02 m, so the fingers really touch.
    """

    def __init__(self, render_mode: str | None = None) -> None:
        super().__init__(render_mode, distance_threshold=0.02, block_gripper=True)

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        cube = np.append(self._draw_xy(), CUBE_HALF)
        return cube, cube + _TOUCH

    def _achieved(self) -> np.ndarray:
        return self.ee_position()

    def _desired(self) -> np.ndarray:
        return self.cube_position() + _TOUCH

    def _tracks_cube(self) -> bool:
        return True


class PushEnv(TableEnv):
    """Push the cube to a goal on the table (fingers closed); success within 0.05 m."""

    def __init__(self, render_mode: str | None = None) -> None:
        super().__init__(render_mode, distance_threshold=0.05, block_gripper=True)

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        return self._cube_and_goal()


class PickPlaceEnv(TableEnv):
    """Grasp the cube and bring it to the goal, on the table or in the air.

    The gripper is free (4-D action); the goal lies at least 0.1 m from the cube in the
    plane, so the cube has to be carried. Its height is drawn as in PandaPickAndPlace-v3:
    the cube centre on the table with probability ``P_TABLE``, else up to ``LIFT_RANGE``
    above it, uniformly. Success, as there: the cube centre within 0.05 m of the goal.
    """

    P_TABLE = 0.3
    LIFT_RANGE = 0.2

    def __init__(self, render_mode: str | None = None) -> None:
        super().__init__(render_mode, distance_threshold=0.05, block_gripper=False)

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        cube, goal = self._cube_and_goal()
        lift = self.np_random.uniform(0.0, self.LIFT_RANGE)
        if self.np_random.random() < self.P_TABLE:
            lift = 0.0
        return cube, goal + np.array([0.0, 0.0, lift])


class PickPlaceWallEnv(TableEnv):
    """Carry the cube over a wall to a goal on the table.

    A static wall, :data:`WALL_HALF` (40 cm long, 2 cm thick, 6 cm high), runs along the
    x-axis of the table at ``y = 0``. The cube lies on one side of it and the goal on the
    other, on the table, each at least ``CLEARANCE`` from it (``|y|`` in
    ``[CLEARANCE, 0.15]``, the side drawn at random), so the cube must be lifted over the
    wall: dragged or carried low, it is stopped or knocked out of the fingers. The wall is
    not in the observation, which keeps PickPlace-v0's layout; it stands where it always
    stands. Success: the cube centre within 0.05 m of the goal.
    """

    CLEARANCE = 0.08

    def __init__(self, render_mode: str | None = None) -> None:
        super().__init__(render_mode, distance_threshold=0.05, block_gripper=False)

    def _add_bodies(self) -> None:
        self.wall = box_body(self.sim, WALL_HALF, [0.0, 0.0, WALL_HALF[2]], [0.6, 0.4, 0.2, 1.0])
        self.sim.changeDynamics(self.wall, -1, lateralFriction=FRICTION)

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        side = 1.0 if self.np_random.random() < 0.5 else -1.0
        x = self.np_random.uniform(-_RANGE, _RANGE, size=2)
        y = self.np_random.uniform(self.CLEARANCE, _RANGE, size=2) * np.array([side, -side])
        return np.array([x[0], y[0], CUBE_HALF]), np.array([x[1], y[1], CUBE_HALF])


class PickPlaceRotateEnv(TableEnv):
    """Pick up a block (:data:`BLOCK_HALF`: 8 x 4 x 4 cm) and set it down on the table at
    the goal, turned to the goal's heading.

    The block lies on the table with its long side at a heading drawn in [-90, 90] degrees;
    the goal, on the table at least 0.1 m from it in the plane, has a heading drawn in the
    same range. The action has a fifth component that turns the hand about the vertical
    (:data:`YAW_SCALE` rad per unit and tick); the fingers close across the hand's heading,
    so the hand must turn to the block's heading to grasp it across its 4 cm width, and to
    the goal's (or half a turn from it) to place it. ``achieved_goal`` and
    ``desired_goal`` are ``(x, y, z, heading)`` (the block's measured); the observation
    gains ``"heading"`` (1,), the hand's, measured. Success: the block's centre within
    0.05 m of the goal and its heading within ``HEADING_TOLERANCE`` of the goal's, the
    block's half-turn symmetry counted.
    """

    OBJECT_HALF = BLOCK_HALF
    TURNS_HAND = True
    HEADING_TOLERANCE = np.radians(10.0)

    def __init__(self, render_mode: str | None = None) -> None:
        self._block_yaw, self.goal_yaw = 0.0, 0.0
        super().__init__(render_mode, distance_threshold=0.05, block_gripper=False)

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        cube, goal = self._cube_and_goal()
        self._block_yaw, self.goal_yaw = self.np_random.uniform(-np.pi / 2, np.pi / 2, size=2)
        return cube, goal

    def _object_orientation(self) -> tuple[float, float, float, float]:
        return tuple(self.sim.getQuaternionFromEuler([0.0, 0.0, self._block_yaw]))

    def _hand_heading(self) -> float:
        return _heading_of(self.sim, self.sim.getLinkState(self.robot, _EE_LINK)[1])

    def _block_heading(self) -> float:
        return _heading_of(self.sim, self.sim.getBasePositionAndOrientation(self.cube)[1])

    def _obs(self) -> dict[str, np.ndarray]:
        obs = super()._obs()
        obs["heading"] = np.array([self._hand_heading()], dtype=np.float32)
        return obs

    def _achieved(self) -> np.ndarray:
        return np.append(self.cube_position(), self._block_heading())

    def _desired(self) -> np.ndarray:
        return np.append(self.goal, self.goal_yaw)

    def _marker_position(self) -> np.ndarray:
        return self.goal.copy()

    def is_success(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """Whether each achieved goal (x, y, z, heading) lies within ``distance_threshold``
        of its desired goal and within ``HEADING_TOLERANCE`` of its heading, up to a half
        turn.

        Parameters
        ----------
        achieved_goal, desired_goal : ndarray, shape (4,) or (B, 4)

        Returns
        -------
        ndarray of bool, shape () or (B,)
        """
        achieved, desired = np.asarray(achieved_goal), np.asarray(desired_goal)
        near = super().is_success(achieved[..., :3], desired[..., :3])
        turn = (achieved[..., 3] - desired[..., 3] + np.pi / 2) % np.pi - np.pi / 2
        return np.asarray(near & (np.abs(turn) < self.HEADING_TOLERANCE))


def _heading_of(sim: BulletClient, quaternion: Sequence[float]) -> float:
    """The heading (rad) of a body's x-axis in the plane, from its orientation (x, y, z, w)."""
    r = sim.getMatrixFromQuaternion(quaternion)  # row-major 3 x 3
    return float(np.arctan2(r[3], r[0]))


def box_body(
    client: Any,
    half_extents: Any,
    position: Any,
    colour: Any,
    mass: float = 0.0,
) -> int:
    """A box body in a PyBullet client (a ``BulletClient``): half extents and position (3,),
    colour RGBA (4,), static where ``mass`` is 0. Returns its body id."""
    shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half_extents)
    look = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half_extents, rgbaColor=colour)
    return client.createMultiBody(mass, shape, look, position)


def box_across(
    rng: np.random.Generator,
    start: np.ndarray,
    end: np.ndarray,
    scene: ObstacleScene | type[ObstacleScene],
) -> np.ndarray | None:
    """Centre and half extents (6,) of a box drawn across the straight path from ``start``
    to ``end`` (3,) with the sizes and clearances of ``scene``, an :class:`ObstacleScene`
    or its class (``HALF_XY``, ``HEIGHT``, ``CLEAR``, ``START_CLEAR``, ``STANDING``), such
    that the Panda hand pointing down (:data:`~cvae_dmp.robot.workspace.PANDA_HAND`) with
    its end effector at either end of the path stays :data:`HAND_CLEAR` clear of it (a task
    whose start or goal puts the hand in the box cannot be done without touching it); None
    where :data:`BOX_DRAWS` draws find no such box."""
    length = float(np.linalg.norm(end[:2] - start[:2]))
    for _ in range(BOX_DRAWS):
        half = np.append(rng.uniform(*scene.HALF_XY, size=2), 0.0)
        half[2] = rng.uniform(*scene.HEIGHT) / 2.0
        radius = float(np.hypot(half[0], half[1]))
        low, high = scene.START_CLEAR + radius, length - scene.CLEAR - radius
        centre = start + rng.uniform(low, max(low, high)) / length * (end - start)
        centre[2] = half[2] if scene.STANDING else max(centre[2], half[2])
        if not any(_hand_meets(point, centre, half) for point in (start, end)):
            return np.concatenate([centre, half])
    return None


def _hand_meets(ee: np.ndarray, centre: np.ndarray, half: np.ndarray) -> bool:
    """Whether the Panda hand with its end effector at ``ee`` (3,) comes within
    :data:`HAND_CLEAR` of the box ``centre``, ``half`` (3,) each."""
    for part in PANDA_HAND:
        met, grown = meeting_box(part, centre, half)
        if np.all(np.abs(np.asarray(ee) - met) < grown + HAND_CLEAR):
            return True
    return False


class ObstacleScene:
    """A static box across the straight path of the task, none of which its demonstrations
    saw (mixed in before the task's environment class).

    Each reset draws the box with the task's cube and goal (redrawn until the straight
    path, :meth:`_path`, is at least ``MIN_PATH`` long in the plane and a box fits across
    it): half extents in the plane in ``HALF_XY``, a height in ``HEIGHT`` (4-12 cm), its
    centre on the path, standing on the table (``STANDING``) or where the path is, its
    footprint at least ``CLEAR`` from the path's end and ``START_CLEAR`` from its start, and
    the hand at either end clear of it (:func:`box_across`). The observation
    gains ``"obstacle"`` (6,): the box's centre and half extents. ``info["collision"]``
    says whether the arm or the cube has touched the box since the reset (PyBullet's
    contact points).
    """

    HALF_XY = (0.02, 0.04)
    HEIGHT = (0.04, 0.12)
    CLEAR = 0.08
    START_CLEAR = 0.08
    MIN_PATH = 0.28
    STANDING = True

    obstacle: int | None = None
    box = np.zeros(6)
    collided = False

    def _path(self, cube: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The start and the end (3,) of the straight path the box stands across."""
        raise NotImplementedError

    def _sample_scene(self) -> tuple[np.ndarray, np.ndarray]:
        for _ in range(1000):
            cube, goal = super()._sample_scene()
            start, end = self._path(cube, goal)
            if np.linalg.norm(end[:2] - start[:2]) >= self.MIN_PATH:
                box = box_across(self.np_random, start, end, self)
                if box is not None:
                    self.box = box
                    return cube, goal
        raise RuntimeError(
            f"no scene with a path of {self.MIN_PATH} m and a box across it in 1000 draws"
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """The task's reset, then a new box across its path (see the class)."""
        if self.obstacle is not None:  # the saved scene has no box: restore it without one
            self.sim.removeBody(self.obstacle)
            self.obstacle = None
        obs, info = super().reset(seed=seed, options=options)
        self.obstacle = box_body(self.sim, self.box[3:], self.box[:3], OBSTACLE_COLOUR)
        self.collided = False
        return {**obs, "obstacle": self.box.astype(np.float32)}, {**info, "collision": False}

    def _obs(self) -> dict[str, np.ndarray]:
        return {**super()._obs(), "obstacle": self.box.astype(np.float32)}

    def step(self, action: np.ndarray):
        """The task's step; ``info["collision"]``: whether the arm or the cube has touched
        the box since the reset."""
        obs, reward, terminated, truncated, info = super().step(action)
        for body in (self.robot, self.cube):
            self.collided |= bool(self.sim.getContactPoints(self.obstacle, body))
        return obs, reward, terminated, truncated, {**info, "collision": self.collided}


class ReachObstacleEnv(ObstacleScene, ReachEnv):
    """Reach, with a box on the straight line from the hand's start (20 cm above the table)
    to the touch point on the cube, held there (no box on the table would meet a hand that
    travels high and comes down onto the cube, as the demonstrations do)."""

    HALF_XY = (0.02, 0.03)
    CLEAR = 0.06
    START_CLEAR = 0.06
    MIN_PATH = 0.21
    STANDING = False

    def _path(self, cube: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.ee_position(), goal


class PickPlaceObstacleEnv(ObstacleScene, PickPlaceEnv):
    """Pick and place, with a box between the cube and the goal; the goal lies on the table
    (a cube carried low, as the demonstrations carry it, meets the box)."""

    P_TABLE = 1.0

    def _path(self, cube: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return cube, goal
