"""Write (or check) the numpy exports of model zips: ``<stem>.npz`` beside each zip, which ``load_policy`` runs where
SB3 and torch are not installed (see ``crawler_gym.inference`` for the format).

    python tools/export_policies.py                 export every shipped model (needs the train extra)
    python tools/export_policies.py export RUN/model.zip ...
    python tools/export_policies.py check           every shipped export is there and belongs to its zip

Run ``export`` after replacing a shipped model.zip or vecnormalize.pkl: ``check`` (numpy only) then passes again.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from crawler_gym.cli_args import ArgumentParser, fail
from crawler_gym.policies import MODELS_DIR, load_policy
from crawler_gym.policy_export import export_policy

PROG = "python tools/export_policies.py"


def main(argv: Sequence[str] | None = None) -> int:
    args_in = list(sys.argv[1:] if argv is None else argv)
    if not args_in or args_in[0] not in ("export", "check", "-h", "--help"):
        args_in.insert(0, "export")
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", metavar="COMMAND", parser_class=ArgumentParser, required=True)
    for cmd, text in (
        ("export", "write <stem>.npz beside each model zip and check its actions against SB3's"),
        ("check", "check that each model zip has its export and that the export belongs to it"),
    ):
        c = sub.add_parser(cmd, help=text, description=text[0].upper() + text[1:] + ".")
        c.add_argument("models", nargs="*", help="model zips or folders (default: every shipped model)")
    args = ap.parse_args(args_in)
    models = [Path(m) for m in args.models] or sorted(MODELS_DIR.glob("*/model.zip"))
    bad = 0
    for m in models:
        label = m.parent.name if m.name == "model.zip" else str(m)
        try:
            if args.cmd == "export":
                out, diff = export_policy(m)
                print(f"{label}: wrote {out} (largest |action - SB3 action| {diff:.2g})")
            else:
                print(f"{label}: ok, {load_policy(m, backend='numpy')!r}")
        except ImportError as exc:
            fail(f"{PROG} {args.cmd}", f"needs the train extra ({exc.name} missing): pip install 'crawler_gym[train]'")
        except (OSError, ValueError) as exc:
            print(f"{label}: {exc}", file=sys.stderr)
            bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
