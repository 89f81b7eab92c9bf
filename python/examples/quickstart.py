"""The Python quick-start, as an installed wheel runs it (CI runs it in a fresh venv whose PATH holds
nothing but the venv's bin folder: no cargo, no Rust toolchain).

    python python/examples/quickstart.py
"""

import shutil
import subprocess
import sys
import sysconfig
import os

import numpy as np

import simrun


def main():
    print(f"cargo on PATH: {shutil.which('cargo')}")

    # A depth estimator is any callable (previous RGB, RGB) -> depth in metres; this one reads
    # everything 20 m away.
    def far(prev, rgb):
        return np.full(rgb.shape[:2], 20.0, dtype=np.float32)

    r = simrun.evaluate(far, map="city", flights=2, suite="primitives-ci", progress=False)
    print("evaluate:", r.outcomes())

    # The Gymnasium environment through one episode, flying the centre section (at the goal).
    env = simrun.Env(map="city", suite="ci")
    obs, info = env.reset(options={"flight": 0})
    steps, total, done = 0, 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(144)
        steps, total, done = steps + 1, total + reward, terminated or truncated
    env.close()
    print(f"env: {steps} steps, reward {total:.1f}, outcome {info['record']['outcome']}")

    # The command line the wheel carries, in the environment's scripts folder.
    exe = os.path.join(sysconfig.get_path("scripts"), "simrun")
    version = subprocess.run([exe, "--version"], check=True, capture_output=True, text=True)
    print("command line:", exe, version.stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
