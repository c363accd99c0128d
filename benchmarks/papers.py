"""The seed papers reproduced: ``mpc-cueing papers`` into ``benchmarks/results/papers/``.

Runs every registered paper's own setup in its full form (``--quick`` for the short one) and
writes ``papers.md`` (one row per claim: the paper's value, the toolkit's, the tolerance,
whether it holds, the method and why), ``papers.json`` and ``figures/``.

Usage::

    python benchmarks/papers.py                 # every paper, full runs
    python benchmarks/papers.py --paper 000     # one paper
    python benchmarks/papers.py --quick --output-dir /tmp/papers
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    from mpc_cueing.cli import main as cli_main

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--output-dir", type=Path, default=HERE / "results" / "papers")
    p.add_argument("--paper", default=None, metavar="N[,N]")
    p.add_argument("--quick", action="store_true")
    a = p.parse_args(argv)
    args = ["papers", "--output-dir", str(a.output_dir)]
    if a.paper:
        args += ["--paper", a.paper]
    if a.quick:
        args.append("--quick")
    return cli_main(args)


if __name__ == "__main__":
    sys.exit(main())
