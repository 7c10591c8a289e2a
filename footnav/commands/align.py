"""`footnav align`: not implemented yet (placeholder so the CLI lists it)."""

from footnav.errors import FootnavError


def register(sub) -> None:
    p = sub.add_parser("align", help="(not implemented yet)")
    p.set_defaults(func=_run)


def _run(args) -> int:
    raise FootnavError("'footnav align' is not implemented yet")
