"""``simrun.envelope``: the safe-speed envelope of depth estimators (Python callables, built-in
methods, ONNX models), as ``simrun envelope`` flies and reports it."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sysconfig
from typing import Callable, Optional, Sequence, Union

from . import _args
from .evaluate import _name_of, evaluate

Method = Union[Callable, str]


def _speed_label(speed: float) -> str:
    """A speed's cell folder, as the command line names it (``v3``, ``v2.5``)."""
    return "v" + f"{speed:.2f}".rstrip("0").rstrip(".")


def _file_stem(method: str) -> str:
    """A method name as the command line's file name (``python:f`` -> ``python_f``)."""
    return re.sub(r"[^A-Za-z0-9.\-]", "_", method)


def _installed_binary() -> Optional[str]:
    """The command line a wheel carries: installed into the environment's scripts folder (the
    venv's ``bin``), whether or not that folder is on ``PATH``."""
    exe = "simrun.exe" if os.name == "nt" else "simrun"
    path = os.path.join(sysconfig.get_path("scripts"), exe)
    return path if os.path.isfile(path) else None


def _binary(simrun_bin) -> str:
    path = (
        simrun_bin
        or os.environ.get("SIMRUN_BIN")
        or _installed_binary()
        or shutil.which("simrun")
    )
    if not path or not os.path.exists(path):
        raise FileNotFoundError(
            "simrun.envelope flies the reference and writes the report with the simrun command line: "
            "set SIMRUN_BIN (or simrun_bin=) to it, or put simrun on PATH "
            "(cargo build --release -p simrun builds target/release/simrun; the wheel of "
            "python/build-wheel.sh carries it)"
        )
    return str(path)


def envelope(
    methods: Union[Method, Sequence[Method]],
    speeds: Sequence[float] = (3.0, 5.0, 8.0, 10.0),
    suite: str = "measuring-ci",
    flights: Optional[int] = None,
    *,
    planner: Optional[str] = None,
    out: Union[str, os.PathLike] = "out/envelope",
    report: Optional[Union[str, os.PathLike]] = None,
    threads: Optional[int] = None,
    name: Optional[str] = None,
    output: str = "metric",
    latency_ms: Optional[float] = None,
    resume: bool = False,
    progress: bool = True,
    simrun_bin: Optional[Union[str, os.PathLike]] = None,
) -> str:
    """Fly the safe-speed envelope and return its report (Markdown, also written to ``report``,
    default ``<out>/envelope.md``, with its figure beside it).

    At every cruise speed of ``speeds`` the suite is flown with the ideal camera ``depth255`` (the
    reference) and with each of ``methods`` on the same flights, one result file per (speed,
    method) under ``out`` (``<out>/v<speed>/<method>.json``), as ``simrun envelope`` flies them;
    the report gives each method's safe speed (the fastest at which it does not fail more than the
    reference, paired one-sided McNemar p >= 0.05 at every speed up to it) and the speed at which
    its failure rate first reaches 10 %.

    ``methods``: one method or a list; each a method name as the command line takes it
    (``"constant"``, ``"depth255:noise=0.25"``, ``"onnx:model.onnx"``, which needs
    ``latency_ms``) or a callable ``estimator(prev_rgb, rgb) -> depth`` as ``simrun.evaluate``
    takes it (``output``, ``name``: its name in the report, ``python:<name>``; default its
    ``__qualname__``). The callables' cells are flown here through ``simrun.evaluate``; the
    reference's, the named methods' and the report by the command line (``simrun_bin``, else
    ``$SIMRUN_BIN``, else ``simrun`` on ``PATH``), which checks every argument before any flight.
    ``resume=True`` continues an envelope already begun (finished cells are not flown again);
    without it, cells already under ``out`` are an error.
    """
    if callable(methods) or isinstance(methods, str):
        methods = [methods]
    methods = list(methods)
    if not methods:
        raise ValueError("methods is empty: give at least one method or callable")
    speeds = [_args.number("speeds", s, 0.0, above=True) for s in speeds]
    if not speeds:
        raise ValueError("speeds is empty: give at least one cruise speed (m/s)")
    flights = _args.integer("flights", flights, 1, 1_000_000)
    threads = _args.integer("threads", threads, 1, 1024)
    latency_ms = _args.number("latency_ms", latency_ms, 0.0)
    resume = bool(_args.boolean("resume", resume))
    progress = bool(_args.boolean("progress", progress))
    callables = [m for m in methods if callable(m)]
    if name is not None and len(callables) != 1:
        raise ValueError("name applies to one callable; give each callable its own __qualname__")
    entries, flown_here = [], []
    for m in methods:
        if isinstance(m, str):
            entries.append(m)
        elif callable(m):
            label = "python:" + (name or _name_of(m))
            entries.append(label)
            flown_here.append((m, label))
        else:
            raise TypeError(f"a method must be a callable or a method name, not {type(m).__name__}")
    out = os.fspath(out)
    report = os.path.join(out, "envelope.md") if report is None else os.fspath(report)
    binary = _binary(simrun_bin)
    args = [binary, "envelope"]
    for e in entries:
        args += ["--method", e]
    args += ["--speeds", ",".join(repr(float(s)) for s in speeds), "--suite", str(suite),
             "--out", out, "--report", report]
    if flights is not None:
        args += ["--flights", str(flights)]
    if planner is not None:
        args += ["--planner", planner]
    if latency_ms is not None:
        args += ["--latency-ms", repr(latency_ms)]
    if threads is not None:
        args += ["--threads", str(threads)]
    if not progress:
        args.append("-q")

    def command(extra):
        done = subprocess.run(args + extra, stderr=None if progress else subprocess.PIPE, text=True)
        if done.returncode != 0:
            raise ValueError(f"simrun envelope failed: {(done.stderr or '').strip() or 'see above'}")

    # The command line first: it checks everything, refuses cells already there unless resuming,
    # and flies the reference and the named methods (never a callable's cells).
    command(["--resume"] if resume else [])
    for f, label in flown_here:
        for s in speeds:
            cell = os.path.join(out, _speed_label(s), _file_stem(label) + ".json")
            journal = cell[: -len(".json")] + ".jsonl"
            if os.path.exists(cell) and not os.path.exists(journal):
                continue
            evaluate(
                f, map="all", flights=flights, suite=str(suite), threads=threads or 1,
                name=label[len("python:"):], output=output, latency_ms=latency_ms,
                planner=planner, cruise_speed=s, out=cell, resume=True, progress=progress,
            )
    command(["--report-only"])
    with open(report, encoding="utf-8") as fh:
        return fh.read()
