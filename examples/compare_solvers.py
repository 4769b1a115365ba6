"""Compare every installed QP backend on the QPs met along a paper run.

For each backend: agreement of the first thrust with an accurate reference
(Clarabel at 1e-10), objective gap, constraint residual and solve time; then the gap
between the LMPC's QP and the nonlinear reference (IPOPT) in cost and closed-loop MSE.

Run: python examples/compare_solvers.py [--scenario paper-case2-disturbed] [--json out.json]
(the same as `lmpc-cvx compare`).
"""

from __future__ import annotations

import argparse

from lmpc_cvx.compare import compare, format_compare
from lmpc_cvx.simulation import write_json_atomic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-case2-disturbed")
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--stride", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    data = compare(args.scenario, steps=args.steps, stride=args.stride)
    print(format_compare(data))
    if args.json:
        print(f"wrote {write_json_atomic(args.json, data)}")


if __name__ == "__main__":
    main()
