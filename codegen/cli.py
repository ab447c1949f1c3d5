"""`hoverfuse generate`: write the filter's C kernels for a precision and symbol prefix."""
from __future__ import annotations


def register(subparsers):
    p = subparsers.add_parser("generate", help="generate the EKF's C kernels from the CasADi model")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--precision", choices=("float", "double"), default="float")
    p.add_argument("--prefix", default="hfk_", help="C symbol prefix of the kernels (default hfk_, which the runtime calls)")
    p.add_argument("--transition", choices=("linear", "exact"), default="linear",
                   help="state transition: Eq. 21/24 (linear, default) or Eq. 20 (exact)")
    p.add_argument("--heading", choices=("full", "paper"), default="full",
                   help="heading model: full-circle [c,s]/|(c,s)| (default) or the paper's Eq. 31")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from hoverfuse.model.ekf import FilterOptions
    from .generate import generate

    for path in generate(args.out, args.precision, args.prefix, FilterOptions(args.transition, args.heading)):
        print(path)
    return 0
