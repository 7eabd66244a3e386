"""Does an installed bellkit work? Imports it, solves the lecture's robot on a line, runs the CLI.

Run by ``make smoke-latest`` (a plain install of the latest versions pyproject.toml allows, outside
the lock) and by tests/install (installs made from the lock). It uses nothing but the installed
package and its core dependencies, and exits non-zero with a message on the first failure.
The numbers are the lecture's printed iterates and converged values (tests/mdp/test_examples.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import bellkit as bk

Q_T2_LEFT = [0.009, 1, 0.891, 0, 0.9, 0, 89.1]
Q_T2_RIGHT = [0.891, 0, 0.009, 0, 89.1, 100, 0.9]


def main() -> int:
    """Check the import, the lecture's numbers and the command line; 0 when all hold."""
    print(f"bellkit {bk.__version__} from {Path(bk.__file__).parent}; numpy {np.__version__}")
    mdp = bk.examples.robot_line()
    sol = bk.value_iteration(mdp, tol=1e-9, record=True)
    np.testing.assert_allclose(sol.history[2][:, 0], Q_T2_LEFT, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol.history[2][:, 1], Q_T2_RIGHT, rtol=0, atol=1e-12)
    assert abs(sol.Q[4, 1] - 470.7259) < 1e-4, sol.Q[4, 1]
    assert [mdp.actions[a] for a in sol.policy] == ["right"] * 6 + ["left"], sol.policy
    exe = Path(sys.executable).with_name("bellkit")
    out = subprocess.run(
        [str(exe), "solve", "robot-line", "--format", "json"], capture_output=True, text=True, env=os.environ
    )
    if out.returncode != 0:
        print(f"bellkit solve robot-line failed ({out.returncode}): {out.stderr}", file=sys.stderr)
        return 1
    doc = json.loads(out.stdout)
    print(f"bellkit solve robot-line: policy {doc.get('policy')}")
    print("smoke: ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
