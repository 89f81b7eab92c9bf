"""``simrun.evaluate``: fly a suite with a Python depth estimator, a built-in method or an ONNX model."""

from __future__ import annotations

import inspect
import json
import os
from typing import Callable, Optional, Union

import numpy as np

from . import _args, _simrun
from .results import Results


def _accepts_depth(f: Callable) -> bool:
    try:
        params = inspect.signature(f).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "depth" or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def _name_of(f: Callable) -> str:
    name = getattr(f, "__qualname__", None) or getattr(type(f), "__qualname__", "estimator")
    return name.replace("<", "").replace(">", "").replace(" ", "_") or "estimator"


def _run_json(run: dict) -> str:
    """The run's settings as the JSON object the native module reads (unset ones left out)."""
    return json.dumps({k: v for k, v in run.items() if v is not None})


def _checked(out, shape: tuple, what: str) -> np.ndarray:
    """The estimator's output as a contiguous float32 array of ``shape``, or an exception naming
    what is wrong with it."""
    a = np.asarray(out)
    if a.ndim == len(shape) + 1 and a.shape[-1] == 1:
        a = a[..., 0]
    if a.shape != shape:
        raise ValueError(
            f"the estimator returned an array of shape {a.shape}{what}; "
            f"it must be {shape}, one depth per pixel"
        )
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise TypeError(f"the estimator returned an array of dtype {a.dtype}; it must be numeric")
    return np.ascontiguousarray(a, dtype=np.float32)


def _bad_depth(value, where: str) -> ValueError:
    return ValueError(
        f"the estimator returned {value} at {where}: depth must be >= 0 (inf for the sky), never NaN"
    )


class _Adapter:
    """What the native module calls each control tick: bytes in, float32 bytes out, with the
    estimator's output checked here so that a mistake is a Python exception naming it."""

    def __init__(self, estimator: Callable):
        self.estimator = estimator
        self.wants_depth = _accepts_depth(estimator)

    def __call__(self, previous: bytes, rgb: bytes, depth: bytes, width: int, height: int, tick: int):
        prev_img = np.frombuffer(previous, dtype=np.uint8).reshape(height, width, 3)
        img = np.frombuffer(rgb, dtype=np.uint8).reshape(height, width, 3)
        if self.wants_depth:
            truth = np.frombuffer(depth, dtype=np.float32).reshape(height, width)
            out = self.estimator(prev_img, img, depth=truth)
        else:
            out = self.estimator(prev_img, img)
        a = _checked(out, (height, width), "")
        bad = np.isnan(a) | (a < 0)
        if bad.any():
            y, x = np.argwhere(bad)[0]
            raise _bad_depth(a[y, x], f"pixel (x {x}, y {y}) of tick {tick}")
        return a.tobytes()


def _view(buffer: bytearray, dtype, shape: tuple) -> np.ndarray:
    """A read-only numpy view of the first frames of a batch buffer (no copy)."""
    count = int(np.prod(shape))
    a = np.frombuffer(buffer, dtype=dtype, count=count).reshape(shape)
    a.flags.writeable = False
    return a


class _BatchAdapter:
    """What the native module calls once a batch (``evaluate(f, batch=B)``): the batch's frames in
    three buffers the native module allocated once and refills in place, viewed here as numpy
    arrays of ``n`` frames without a copy; float32 bytes of ``n`` depth maps out, checked."""

    def __init__(self, estimator: Callable):
        self.estimator = estimator
        self.wants_depth = _accepts_depth(estimator)

    def __call__(self, previous, rgb, depth, ticks, n: int, width: int, height: int):
        prev_img = _view(previous, np.uint8, (n, height, width, 3))
        img = _view(rgb, np.uint8, (n, height, width, 3))
        if self.wants_depth:
            truth = _view(depth, np.float32, (n, height, width))
            out = self.estimator(prev_img, img, depth=truth)
        else:
            out = self.estimator(prev_img, img)
        a = _checked(out, (n, height, width), f" for a batch of {n} frames")
        bad = np.isnan(a) | (a < 0)
        if bad.any():
            k, y, x = np.argwhere(bad)[0]
            raise _bad_depth(
                a[k, y, x], f"pixel (x {x}, y {y}) of frame {k} of the batch (tick {ticks[k]} of its flight)"
            )
        return a.tobytes()


def evaluate(
    estimator: Union[Callable, str],
    map: str = "city",
    flights: Optional[int] = None,
    suite: str = "paper",
    threads: int = 1,
    *,
    seed: Optional[int] = None,
    worlds: Optional[Union[str, os.PathLike]] = None,
    output: str = "metric",
    name: Optional[str] = None,
    latency_ms: Optional[float] = None,
    latency_profile: Optional[str] = None,
    weights: Optional[Union[str, os.PathLike]] = None,
    out: Optional[Union[str, os.PathLike]] = None,
    resume: bool = False,
    progress: bool = True,
    altitude_mode: Optional[str] = None,
    canopy: Optional[bool] = None,
    planner: Optional[str] = None,
    depth_units: Optional[str] = None,
    cruise_speed: Optional[float] = None,
    threat_distance: Optional[float] = None,
    batch: Optional[int] = None,
    **settings,
) -> Results:
    """Fly ``flights`` flights of ``suite`` on ``map`` (or ``"all"``) and return the result, the
    structure the command line writes (``Results``, a ``dict``; ``.table()`` prints it).

    ``estimator`` is either a method name as the command line takes it (``"depth255"``, ``"ours"``,
    ``"onnx:model.onnx"``, ``"depth255-rel:noise=0.3"``) or a callable
    ``estimator(prev_rgb, rgb) -> depth``: ``prev_rgb`` and ``rgb`` are read-only uint8 arrays
    (H x W x 3) of the previous and the current frame (on a flight's first tick both are the
    current frame), and ``depth`` is an H x W array. A callable with a ``depth`` keyword parameter
    is also given the ground-truth depth (float32 metres, ``inf`` for the sky), for oracles and tests.

    ``output="metric"``: the values are metres, read as the ideal 255 m camera reads them (clipped
    to 255 m; returning the ground truth flies exactly as ``depth255``). ``output="relative"``:
    larger is farther up to an unknown scale, normalised per frame to 0-255 as the learned methods'
    output is.

    The callable runs with the GIL held, on ``threads`` worker threads (default 1; the outcomes do
    not depend on it). ``latency_ms`` is the simulated time between a frame and its command
    (default 0 for a callable; a method's own default otherwise); ``latency_profile`` (``"nano"``,
    ``"xavier"``, ``"rtx2070"``) flies a built-in method with the paper's inference time on that
    device instead. A callable is named
    ``python:<name>`` in the result (default: its ``__qualname__``).

    With ``out``, finished flights are journalled to ``<out>.jsonl`` and the result file is written
    as the command line writes it; ``resume=True`` continues an interrupted run. An exception raised
    by the estimator, or a wrong output (shape, NaN, negative depth), stops the run and is raised
    here; no result file is written. Ctrl-C stops every flight at its next tick and raises
    ``KeyboardInterrupt``.

    The protocol (the planner rule and what its image is in) is the suite's: a suite file's
    ``[protocol]`` table sets it, so ``suite=NAME`` alone selects a protocol. ``planner`` (``"paper"``,
    ``"perez"``, ``"clearance"``), ``depth_units`` (``"native"``, ``"metric"``), ``cruise_speed``
    and ``threat_distance`` override it, as the command line's flags do. Under metric depth units a
    callable must return metres (``output="metric"``).

    ``batch=B`` flies up to ``B`` flights in lockstep and calls a callable once a tick with all their
    frames: ``prev_rgb`` and ``rgb`` are then (b, H, W, 3) uint8 arrays with b <= B, ``depth`` (if
    asked for) is (b, H, W), and it returns (b, H, W) depth, one map per frame, in order. Each frame
    must be estimated on its own (the batch's make-up changes from tick to tick), so the flights and
    outcomes are those of the unbatched run. The arrays are views of buffers reused by the next
    batch: copy what you keep. For a method name, ``batch`` batches a learned network or an ONNX
    model as ``--batch`` does.

    Any other setting of a run (``RunSpec``'s fields, the command line's flags: ``physics_hz=400``,
    ``altitude=[2.0, 4.0]`` or ``"world"``, ``renderer="wgpu"``) is passed through as a keyword; an
    unknown one is a ``ValueError`` naming it.
    """
    flights = _args.integer("flights", flights, 1, 1_000_000)
    seed = _args.integer("seed", seed, 0, 2**64 - 1)
    threads = _args.integer("threads", threads, 1, 1024)
    latency_ms = _args.number("latency_ms", latency_ms, 0.0)
    cruise_speed = _args.number("cruise_speed", cruise_speed, 0.0, above=True)
    threat_distance = _args.number("threat_distance", threat_distance, 0.0, above=True)
    batch = _args.integer("batch", batch, 1, 4096)
    canopy = _args.boolean("canopy", canopy)
    resume = bool(_args.boolean("resume", resume))
    progress = bool(_args.boolean("progress", progress))
    # The run's settings, as `RunSpec` fields (crates/experiment/src/spec.rs): the one place they
    # cross into the native module; `settings` passes any other field through (`physics_hz=400`,
    # `altitude=[2.0, 4.0]`, `renderer="wgpu"`), and an unknown one is an error naming it.
    run = dict(
        map=map,
        suite=str(suite),
        flights=flights,
        seed=seed,
        threads=threads,
        worlds=None if worlds is None else os.fspath(worlds),
        latency_ms=latency_ms,
        altitude_mode=altitude_mode,
        canopy=canopy,
        planner=planner,
        depth_units=depth_units,
        cruise_speed=cruise_speed,
        threat_distance=threat_distance,
        batch=batch,
    )
    for key, value in settings.items():
        if key in run or key in ("method", "weights", "latency_profile"):
            raise TypeError(f"evaluate() got {key!r} twice")
        run[key] = value
    common = dict(
        out=None if out is None else os.fspath(out),
        resume=resume,
        progress=progress,
    )
    if isinstance(estimator, str):
        if name is not None or output != "metric":
            raise ValueError("name and output apply to a callable estimator, not to a method name")
        run.update(
            method=estimator,
            latency_profile=latency_profile,
            weights=None if weights is None else os.fspath(weights),
        )
        text = _simrun.evaluate(None, _run_json(run), **common)
    elif callable(estimator):
        if weights is not None or latency_profile is not None:
            raise ValueError(
                "weights and latency_profile apply to built-in methods, not to a callable"
            )
        text = _simrun.evaluate(
            _Adapter(estimator) if batch is None else _BatchAdapter(estimator),
            _run_json(run),
            name=name or _name_of(estimator),
            output=output,
            **common,
        )
    else:
        raise TypeError(
            f"estimator must be a callable or a method name, not {type(estimator).__name__}"
        )
    return Results(json.loads(text))
