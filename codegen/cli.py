"""`hoverfuse generate`: write every kernel set (the paper filter's hf_kernels, the bias-aware filter's
hf_bias_kernels) for a precision and symbol prefix, as firmware_c/{ekf,bias}/generated/<precision>/ hold them."""
from __future__ import annotations


def register(subparsers):
    p = subparsers.add_parser("generate", help="generate both filters' C kernels from the CasADi models")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--precision", choices=("float", "double"), default="float")
    p.add_argument("--prefix", default="hfk_", help="C symbol prefix of the kernels (default hfk_, which the runtime calls)")
    p.add_argument("--transition", choices=("linear", "exact"), default="linear",
                   help="the paper filter's state transition: Eq. 21/24 (linear, default) or Eq. 20 (exact)")
    p.add_argument("--heading", choices=("full", "paper"), default="full",
                   help="the paper filter's heading model: full-circle [c,s]/|(c,s)| (default) or Eq. 31")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from hoverfuse.model.ekf import FilterOptions
    from . import generate_bias
    from .generate import generate

    paths = generate(args.out, args.precision, args.prefix, FilterOptions(args.transition, args.heading))
    paths += generate_bias.generate(args.out, args.precision, args.prefix)
    for path in paths:
        print(path)
    return 0
