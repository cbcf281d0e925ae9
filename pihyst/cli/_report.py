"""What ``pihyst fit`` (and ``fit --rate``) does with a result: write the model file, print the
report or its JSON summary."""

from __future__ import annotations

import json

from ..files._outputs import write_output


def write_and_report(args, res, inputs: tuple) -> int:
    """Write ``res.model`` to ``args.output`` (if given, never over an input), then print the
    report (or ``--json`` summary); the command's exit code."""
    from ..files.modelfile import dumps

    if args.output:
        write_output(args.output, dumps(res.model), inputs=inputs, force=args.force)
    if args.json:
        print(json.dumps({**res.summary(), "model_file": args.output and str(args.output)}, indent=2))
    else:
        print(res.report())
        if args.output:
            print(f"wrote {args.output}")
    return 0
