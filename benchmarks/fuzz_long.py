"""The long fuzz run: tests/test_fuzz.py with many more, freshly drawn examples.

Not part of the suite (pytest collects tests/ only). It prints, for each fuzz target, how
many examples ran and how they ended (hypothesis statistics: the exit codes seen), and a
failing example with the blob to reproduce it. `--process` runs each damaged file through a
real `aerovis` process, which also checks that nothing but aerovis's own lines reaches
stderr (slower: about 1.5 s a case for the start-up).

    python benchmarks/fuzz_long.py                  # 20 times the CI examples, in-process
    python benchmarks/fuzz_long.py --scale 5 --process
    python benchmarks/fuzz_long.py -k damaged_jpeg  # one target
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=20.0,
                        help="examples per target, as a multiple of the CI run's")
    parser.add_argument("--process", action="store_true",
                        help="run damaged media through real processes")
    parser.add_argument("--seed-ci", action="store_true",
                        help="draw the CI run's examples (derandomised) instead of new ones")
    parser.add_argument("-k", default=None, help="only the targets matching this expression")
    args = parser.parse_args()
    env = {**os.environ, "AEROVIS_FUZZ_SCALE": str(args.scale),
           "AEROVIS_FUZZ_RANDOM": "0" if args.seed_ci else "1",
           "AEROVIS_FUZZ_PROCESS": "1" if args.process else "0"}
    command = [sys.executable, "-m", "pytest", str(REPO / "tests" / "test_fuzz.py"), "-q",
               "-p", "no:cacheprovider", "--hypothesis-show-statistics"]
    if args.k:
        command += ["-k", args.k]
    started = time.monotonic()
    result = subprocess.run(command, cwd=REPO, env=env)
    print(f"fuzz_long: scale {args.scale:g}, {'process' if args.process else 'in-process'}, "
          f"{time.monotonic() - started:.0f} s, pytest exit {result.returncode}")
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
