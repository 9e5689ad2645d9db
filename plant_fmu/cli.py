"""``auv-fmu``: build the plant FMU.

    auv-fmu build [--fmi 2|3] [-o PATH]     compile and package (default ./AUVPlant-fmi<N>.fmu)
    auv-fmu path  [--fmi 2|3]               build into the user cache if needed, print the path
    auv-fmu validate PATH                   run fmpy's validation on an FMU
"""

from __future__ import annotations

import argparse
import sys

from .build import BuildError, build_fmu, cached_fmu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="auv-fmu", description="Build the AUV plant FMU (FMI 2.0/3.0, CS + ME).")
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="compile and package the FMU")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    b.add_argument("-o", "--output", help="output .fmu path (default ./AUVPlant-fmi<N>.fmu)")
    b.add_argument("--cc", help="C compiler (default $CC or gcc)")
    p = sub.add_parser("path", help="print the path of the cached FMU, building it if needed")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    v = sub.add_parser("validate", help="validate an FMU with fmpy")
    v.add_argument("fmu")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "build":
            print(build_fmu(args.fmi, args.output, cc=args.cc))
        elif args.cmd == "path":
            print(cached_fmu(args.fmi))
        else:
            from fmpy.validation import validate_fmu

            problems = validate_fmu(args.fmu)
            for pr in problems:
                print(pr)
            print(f"{args.fmu}: {'OK' if not problems else f'{len(problems)} problem(s)'}")
            return 1 if problems else 0
    except (BuildError, ValueError, OSError) as exc:
        print(f"auv-fmu: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
