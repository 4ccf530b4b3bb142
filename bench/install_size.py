"""Install time and size of the core install and of every extra: ``pip install .`` against ``.[all]``.

Each install goes into a new virtual environment, with pip's cache off, so the time
includes each download (from the package index this machine reaches). The size is
the environment's site-packages, pip itself included; the count is ``pip list``'s.
``--test-install`` times make test's install instead, ``pip install -e '.[test]'``,
without pip's byte-compiling (``--no-compile``, as the Makefile installs) and with it,
the two taken in turn.

    python bench/install_size.py [--repeats 3] [--test-install]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _size_mib(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file() and not p.is_symlink()) / 2**20


def install(spec: str, root: Path, *options: str) -> tuple[float, float, int]:
    """Seconds to install ``spec`` (pip ``options`` first) into a new venv under ``root``, its site-packages in
    MiB, and its packages."""
    venv = root / "venv"
    shutil.rmtree(venv, ignore_errors=True)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    start = time.perf_counter()
    subprocess.run([python, "-m", "pip", "install", "-q", "--no-cache-dir", *options, spec], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    site = next((venv / "lib").glob("python3*/site-packages"))
    listed = subprocess.run([python, "-m", "pip", "list", "--format", "freeze"], check=True, capture_output=True,
                            text=True).stdout.split()
    return seconds, _size_mib(site), len(listed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--test-install", action="store_true", help="make test's install, compiled or not")
    args = parser.parse_args()
    if args.test_install:
        cases = {"make test's: `pip install --no-compile -e '.[test]'`": ("--no-compile", "-e", f"{REPO}[test]"),
                 "the same byte-compiled (pip's default)": ("-e", f"{REPO}[test]")}
    else:
        cases = {"core: `pip install momentmatch`": (str(REPO),),
                 "every extra: `pip install 'momentmatch[all]'`": (f"{REPO}[all]",)}
    print("| install | time (median) | site-packages | packages |")
    print("| --- | ---: | ---: | ---: |")
    runs: dict[str, list] = {name: [] for name in cases}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeats):  # in turn, so that a slow spell of the index or the machine hits both
            for name, arguments in cases.items():
                *options, spec = arguments
                runs[name].append(install(spec, Path(folder), *options))
    for name, done in runs.items():
        seconds = statistics.median(r[0] for r in done)
        print(f"| {name} | {seconds:.0f} s | {done[-1][1]:.0f} MiB | {done[-1][2]} |")


if __name__ == "__main__":
    main()
