"""``spatwin design``: write a design file (the default, or with flags applied) or check one.

``spatwin design --template --out my-spa.json`` writes the default design; edit it and give it
to ``geometry``, ``fea``, ``fea-dataset``, ``bench``, ``study``, ``compare`` or ``twin`` as
``--design my-spa.json``. ``spatwin design --design my-spa.json --length-mm 160 --out b.json``
writes a variant; without ``--out`` the file is printed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from studies.commands._args import add_design_arguments, design_from_args, theta_deg

NAME = "design"
HELP = "write a design file (JSON of every SPADesign field: --template for the default)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``spatwin design``."""
    parser.add_argument("--template", action="store_true",
                        help="the default design (no --design, no field flags)")
    parser.add_argument("--theta", type=theta_deg, default=None,
                        help="chamber angle, deg (35..145; default: the file's, or 90)")
    parser.add_argument("--out", type=Path, default=None,
                        help="write the design file here (default: print it)")
    add_design_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Validate the design, print or write its file and its content hash; returns 0."""
    from geometry.design_file import design_to_dict, write_design
    from studies.atomic import check_writable
    from studies.errors import UsageError

    given = [k for k, v in vars(args).items() if k.startswith("design") and v is not None]
    if args.template and (given or args.theta is not None):
        raise UsageError("--template writes the default design; leave out --design, --theta "
                         "and the field flags, or leave out --template")
    design = design_from_args(args, theta=args.theta)
    if args.out is None:
        print(json.dumps(design_to_dict(design), indent=2))
        return 0
    check_writable(args.out, flag="--out", suffixes=(".json",))
    write_design(design, args.out)
    print(f"wrote {args.out}: design {design.content_hash()[:12]}")
    return 0
