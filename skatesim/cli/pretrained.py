"""`skatesim pretrained list | show | check | hash | export`: the policies shipped in the package."""
from __future__ import annotations

import json


def _list(args) -> int:
    from skatesim.pretrained import listing

    rows = listing.rows()
    if args.json:
        print(json.dumps(listing.listing_json(rows)))
    else:
        print("\n".join(listing.listing_lines(rows)))
    return 0


def _show(args) -> int:
    from skatesim.pretrained import listing

    print(listing.show_text(args.name), end="")
    return 0


def _check(args) -> int:
    from skatesim import pretrained
    from skatesim.train.deploy.pretrained import check

    bad = 0
    for n in args.names or pretrained.names():
        try:
            pretrained.verified_weights(n)  # a changed policy.pt fails here, before any figure is measured
        except pretrained.PretrainedError as e:
            print(f"FAIL {n}: {e}")
            bad += 1
            continue
        for r in check(n):
            print(f"{'ok  ' if r.ok else 'FAIL'} {n}: {r.key} {r.now:.4g} now vs {r.shipped:.4g} shipped "
                  f"({r.tolerance})")
            bad += not r.ok
    return 1 if bad else 0


def _hash(args) -> int:
    """Each policy.pt's sha256 against its manifest's; ``--write`` records the current one."""
    from skatesim import pretrained

    bad = 0
    for n in args.names or pretrained.names():
        d = pretrained.folder(n)
        found = pretrained.file_sha256(d / pretrained.WEIGHTS)
        recorded = pretrained.manifest(n).get(pretrained.WEIGHTS_HASH)
        if args.write and found != recorded:
            pretrained.record_weights_hash(n)
            state = "recorded" if recorded is None else f"recorded (was {recorded[:16]})"
        else:
            state = "ok" if found == recorded else ("not recorded" if recorded is None else
                                                    f"MISMATCH: the manifest records {recorded[:16]}")
            bad += found != recorded
        print(f"{n}: {pretrained.WEIGHTS} sha256 {found[:16]} {state}")
    return 1 if bad else 0


def _export(args) -> int:
    from skatesim.train.deploy.pretrained import export_pretrained

    print(export_pretrained(args.run, args.name, commit=args.commit, description=args.description))
    return 0


def add_pretrained_commands(sub) -> None:
    """Add `pretrained {list,check,export}` to the skatesim parser's subcommands."""
    p = sub.add_parser("pretrained", help="policies shipped in the package (pretrained:NAME)",
                       description='Policies shipped in the package (pretrained:NAME).')
    ps = p.add_subparsers(dest="pretrained_command", required=True)
    ls = ps.add_parser("list", help="the shipped policies, their training and their figures",
                       description="The shipped policies: task, system, engine, recipe, env steps over every stage, "
                                   "held-out successes (k of N terrains per engine), the recommended one per task "
                                   "and system.")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(func=_list)
    sh = ps.add_parser("show", help="one shipped policy's training, held-out successes and whole manifest",
                       description="One shipped policy: its task, system, engine, recipe, env steps per stage, "
                                   "held-out successes, then its whole manifest.")
    sh.add_argument("name", metavar="NAME", help="a shipped policy (skatesim pretrained list)")
    sh.set_defaults(func=_show)
    ck = ps.add_parser("check", help="check each policy.pt's hash, then measure each manifest figure again now",
                       description="Check each policy.pt against its manifest's sha256, then measure each manifest "
                                   "figure again now (what tests/pretrained/test_pretrained.py does).")
    ck.add_argument("names", nargs="*", metavar="NAME", help="default: all")
    ck.set_defaults(func=_check)
    hs = ps.add_parser("hash", help="each policy.pt's sha256 against the one its manifest records",
                       description="Each policy.pt's sha256 against the one its manifest records (exit 1 if any "
                                   "differs or is missing); --write records the current files' hashes.")
    hs.add_argument("names", nargs="*", metavar="NAME", help="default: all")
    hs.add_argument("--write", action="store_true",
                    help="record each policy.pt's sha256 in its manifest (for weights known to be right)")
    hs.set_defaults(func=_hash)
    ex = ps.add_parser("export", help="ship a finished run's final policy as skatesim/pretrained/NAME",
                       description="Ship a finished run's final policy as skatesim/pretrained/NAME.")
    ex.add_argument("--run", required=True, metavar="RUN_DIR")
    ex.add_argument("--name", required=True, help="<task>_<system>_<engine>_<recipe>, e.g. goal_fs-cs_mujoco_paper")
    ex.add_argument("--commit", help="the commit the run was trained at (default: this checkout's HEAD)")
    ex.add_argument("--description", default="", help="what to use it for, one line")
    ex.set_defaults(func=_export)
