"""``simrun.Env``: one flight of a simrun suite per episode, as a ``gymnasium.Env``."""

from __future__ import annotations

import json
import os
from numbers import Integral
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _simrun

#: Bounds of the ``velocity`` action: world-frame vx, vy, vz (m/s) and yaw rate (rad/s).
VELOCITY_LOW = np.array([-5.0, -5.0, -2.0, -1.0], dtype=np.float32)
VELOCITY_HIGH = -VELOCITY_LOW


class Env(gym.Env):
    """Flight ``i`` of a suite on one map, one control period (0.1 s) per step.

    Parameters
    ----------
    map:
        ``blocks``, ``city``, ``coastline`` or ``neighborhood`` (or a map of ``worlds``).
    suite:
        ``paper`` (400 flights per map) or a suite TOML file, as ``simrun --suite``.
    worlds:
        A directory of world files to use instead of the embedded ones, as ``simrun --worlds``.
    action:
        ``"section"``: ``Discrete(289)``, a planner section ``row * 17 + col`` (144 is the centre:
        fly at the goal), turned into a velocity command exactly as the paper's pilot turns the
        planner's choice into one. ``"velocity"``: ``Box(4)``, world-frame velocity (m/s) and yaw
        rate (rad/s), clipped to ``VELOCITY_LOW``/``VELOCITY_HIGH``.
    flights, suite_seed, altitude_mode, canopy:
        Overrides of the suite's, as the command line's ``--flights``, ``--seed``,
        ``--altitude-mode`` and ``--canopy``. (``suite_seed`` chooses the suite's flights; Gymnasium's
        ``reset(seed=...)`` seeds which flight an episode flies.)
    collision_penalty:
        Subtracted from the reward of the step that collides.

    Observations are a ``Dict``: ``rgb`` (uint8, HxWx3), ``depth`` (float32 metres along the optical
    axis, ``inf`` where nothing is hit), ``pose`` (float32: the camera's pose, the one the frame was
    rendered from: its optical centre x, y, z in metres, world frame z up, at the drone's nose 0.15 m
    ahead of the body's centre, then the camera-to-world quaternion x, y, z, w), ``velocity``
    (float32, m/s, world frame) and ``goal`` (float32, the route's goal, world frame).

    The camera is a pinhole with ``intrinsics`` ``(fx, fy, cx, cy)`` in pixels; its axes are ``x``
    forward (the optical axis), ``y`` left, ``z`` up. Pixel ``(row, col)`` (centre at ``col + 0.5``,
    ``row + 0.5``) sees the world point ``p + R @ (d * [1, -(col + 0.5 - cx) / fx, -(row + 0.5 - cy)
    / fy])``, with ``p`` and ``R`` from ``pose`` and ``d`` its ``depth``; ``Env.points(obs)`` does
    this for every pixel.

    The reward is the step's progress towards the goal (the decrease of the body centre's horizontal
    distance, in metres), minus ``collision_penalty`` on a collision. ``terminated`` on a collision or on
    reaching the goal (within the suite's reach radius), ``truncated`` when the route's time limit
    passes. ``info`` has ``flight``, ``time`` and ``status``; at the end also ``record``, the
    flight's record as in result files (its 64-bit ``world_seed`` as ``numpy.uint64``, so that
    Gymnasium's ``SyncVectorEnv`` and ``AsyncVectorEnv`` can batch it).

    ``reset(seed=s)`` picks a flight with the environment's random generator;
    ``reset(options={"flight": i})`` starts flight ``i``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        map: str = "city",
        suite: str = "paper",
        worlds: Optional[str] = None,
        action: str = "section",
        flights: Optional[int] = None,
        suite_seed: Optional[int] = None,
        altitude_mode: Optional[str] = None,
        canopy: Optional[bool] = None,
        collision_penalty: float = 10.0,
        render_mode: Optional[str] = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: use None or 'rgb_array'")
        self.render_mode = render_mode
        run = dict(
            map=map,
            suite=str(suite),
            worlds=None if worlds is None else os.fspath(worlds),
            flights=flights,
            seed=suite_seed,
            altitude_mode=altitude_mode,
            canopy=canopy,
        )
        self._session = _simrun.Session(
            json.dumps({k: v for k, v in run.items() if v is not None})
        )
        h, w = self._session.image_size
        rows, cols = self._session.sections
        self.collision_penalty = float(collision_penalty)
        if action == "section":
            self.action_space = spaces.Discrete(rows * cols)
        elif action == "velocity":
            self.action_space = spaces.Box(VELOCITY_LOW, VELOCITY_HIGH, dtype=np.float32)
        else:
            raise ValueError(f"action {action!r}: use 'section' or 'velocity'")
        self._action = action
        inf = np.float32(np.inf)
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (h, w, 3), dtype=np.uint8),
                "depth": spaces.Box(0.0, inf, (h, w), dtype=np.float32),
                "pose": spaces.Box(-inf, inf, (7,), dtype=np.float32),
                "velocity": spaces.Box(-inf, inf, (3,), dtype=np.float32),
                "goal": spaces.Box(-inf, inf, (3,), dtype=np.float32),
            }
        )
        self._raw: Optional[dict] = None
        self._distance = 0.0

    @property
    def intrinsics(self) -> tuple:
        """The camera's pinhole intrinsics in pixels: ``(fx, fy, cx, cy)``."""
        return self._session.intrinsics

    def points(self, obs: dict) -> np.ndarray:
        """The world point (x, y, z, metres) each pixel of ``obs`` sees, as an HxWx3 float64 array
        (``inf`` where nothing is hit): its depth along the camera's ray, through ``pose``."""
        fx, fy, cx, cy = self.intrinsics
        depth = np.asarray(obs["depth"], dtype=np.float64)
        h, w = depth.shape
        rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
        rays = np.stack([np.ones_like(cols), -(cols + 0.5 - cx) / fx, -(rows + 0.5 - cy) / fy], -1)
        pose = np.asarray(obs["pose"], dtype=np.float64)
        x, y, z, qw = pose[3:7]
        rot = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw)],
                [2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw)],
                [2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y)],
            ]
        )
        with np.errstate(invalid="ignore"):
            points = pose[:3] + (depth[..., None] * rays) @ rot.T
        points[~np.isfinite(depth)] = np.inf
        return points

    @property
    def flights(self) -> int:
        """The number of flights in the suite (valid ``options["flight"]`` values)."""
        return self._session.flights

    def _obs(self, raw: dict) -> dict:
        h, w = raw["height"], raw["width"]
        return {
            # Views of this step's own bytearrays (writable, shared with nothing): no copy.
            "rgb": np.frombuffer(raw["rgb"], dtype=np.uint8).reshape(h, w, 3),
            "depth": np.frombuffer(raw["depth"], dtype=np.float32).reshape(h, w),
            "pose": np.array(raw["camera_position"] + raw["camera_rotation"], dtype=np.float32),
            "velocity": np.array(raw["velocity"], dtype=np.float32),
            "goal": np.array(raw["goal"], dtype=np.float32),
        }

    @staticmethod
    def _goal_distance(raw: dict) -> float:
        p, g = raw["position"], raw["goal"]
        return float(np.hypot(g[0] - p[0], g[1] - p[1]))

    def _info(self, raw: dict) -> dict:
        info: dict[str, Any] = {
            "flight": raw["flight"],
            "time": raw["time"],
            "status": raw["status"],
        }
        if raw["record"] is not None:
            info["record"] = _batchable(json.loads(raw["record"]))
        return info

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        options = options or {}
        if "flight" in options:
            flight = options["flight"]
            if (
                isinstance(flight, bool)
                or not isinstance(flight, Integral)
                or not 0 <= int(flight) < self.flights
            ):
                raise ValueError(
                    f"flight {flight!r}: the suite has flights 0 to {self.flights - 1}"
                )
            flight = int(flight)
        else:
            flight = int(self.np_random.integers(self.flights))
        raw = self._session.reset(flight)
        self._raw = raw
        self._distance = self._goal_distance(raw)
        return self._obs(raw), self._info(raw)

    def step(self, action):
        if self._raw is None:
            raise RuntimeError("call reset() before step()")
        if self._action == "section":
            n = self.action_space.n
            if isinstance(action, np.ndarray) and action.shape == ():
                action = action.item()
            if isinstance(action, bool) or not isinstance(action, Integral) or not 0 <= action < n:
                raise ValueError(f"action {action!r}: a section index 0 to {n - 1} ({n} sections)")
            raw = self._session.step_section(int(action))
        else:
            try:
                a = np.asarray(action, dtype=np.float32)
            except (TypeError, ValueError):
                a = None
            if a is None or a.shape != (4,) or not np.isfinite(a).all():
                raise ValueError(
                    f"action {action!r}: a velocity action is 4 finite numbers "
                    "(vx, vy, vz in m/s, yaw rate in rad/s)"
                )
            a = np.clip(a, VELOCITY_LOW, VELOCITY_HIGH)
            raw = self._session.step_velocity([float(a[0]), float(a[1]), float(a[2])], float(a[3]))
        self._raw = raw
        distance = self._goal_distance(raw)
        reward = self._distance - distance
        self._distance = distance
        status = raw["status"]
        if status == "collision":
            reward -= self.collision_penalty
        terminated = status in ("collision", "reached")
        truncated = status == "timeout"
        return self._obs(raw), float(reward), terminated, truncated, self._info(raw)

    def render(self):
        if self.render_mode == "rgb_array" and self._raw is not None:
            # A copy: the observation's own array views the same buffer, and an agent may have
            # changed it in place.
            return self._obs(self._raw)["rgb"].copy()
        return None

    def close(self):
        """End the environment's flight thread; a closed environment cannot be reset again."""
        self._raw = None
        self._session.close()


def _batchable(value):
    """A record with every integer beyond a C long (the 64-bit world seed) as ``numpy.uint64``, so
    that Gymnasium's vector environments can batch ``info`` (they store integers as C longs)."""
    if isinstance(value, dict):
        return {k: _batchable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_batchable(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool) and value > 2**63 - 1:
        return np.uint64(value)
    return value
