"""Result files as plain Python objects."""

from __future__ import annotations

import json
import os
from typing import Union

from . import _simrun


class Results(dict):
    """A result file: the JSON object the command line writes (``suite``, ``method``, ``settings``,
    ``runs`` with each map's ``summary`` and ``flights``, ...), as a ``dict``."""

    def table(self) -> str:
        """The command line's summary table."""
        return _simrun.summary_table(json.dumps(self))

    def rates(self) -> dict:
        """Collision rate of each map (a fraction of its flights, as in the file)."""
        return {r["map"]: r["summary"]["collision_rate"] for r in self["runs"]}

    def outcomes(self) -> dict:
        """Each map's outcomes as fractions of its flights: ``success`` (reached the goal),
        ``collision``, ``timeout`` and ``failure`` (collision or timeout), and the mean route
        ``completion`` (``None`` in files written before it was recorded)."""
        out = {}
        for r in self["runs"]:
            s = r["summary"]
            n = max(s["flights"], 1)
            done = [f["completion"] for f in r["flights"] if f.get("completion") is not None]
            out[r["map"]] = {
                "success": s["reached"] / n,
                "collision": s["collisions"] / n,
                "timeout": s["timeouts"] / n,
                "failure": (s["flights"] - s["reached"]) / n,
                "completion": sum(done) / len(done) if done else None,
            }
        return out

    def flights(self) -> list:
        """Every flight's record, with its ``map`` and the ``method``, as a list of dicts."""
        rows = []
        for r in self["runs"]:
            for f in r["flights"]:
                row = {"map": r["map"], "method": self["method"]}
                row.update({k: v for k, v in f.items() if k != "collision"})
                c = f.get("collision")
                row["collision_kind"] = c["kind"] if c else None
                row["collision_speed"] = c["speed"] if c else None
                rows.append(row)
        return rows

    def frame(self):
        """The flights as a pandas ``DataFrame`` (needs pandas: ``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError as e:
            raise ImportError("Results.frame() needs pandas: pip install pandas") from e
        return pd.DataFrame(self.flights())


def load_results(path: Union[str, os.PathLike], frame: bool = False):
    """Read a result file (checked by simrun's own reader: a truncated or foreign file is a
    ``ValueError`` naming it). ``frame=True`` returns the flights as a pandas ``DataFrame``."""
    r = Results(json.loads(_simrun.read_results(os.fspath(path))))
    return r.frame() if frame else r


def table(results: dict) -> str:
    """The command line's summary table of a result (from ``evaluate`` or ``load_results``)."""
    return _simrun.summary_table(json.dumps(results))
