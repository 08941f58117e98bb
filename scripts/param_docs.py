"""The parameter table as Markdown: one row per parameter, from ``core/params.py``'s
table (its bounds describe themselves), for scripts/gen_radio_docs.py and
scripts/gen_medium_docs.py."""

from __future__ import annotations

import json

from commserver.core.params import Param, Rule

HEADER = [
    "| parameter | default | accepted values | unit | per robot | meaning |",
    "|---|---|---|---|---|---|",
]


def rows(params: tuple[Param, ...]) -> list[str]:
    """The header and a row per parameter."""
    return HEADER + [
        f"| `{p.name}` | `{'null' if p.unset else json.dumps(p.default, default=list)}` "
        f"| {p.check.describe()} "
        f"| {p.unit or '—'} | {p.role or '—'} | {p.doc} |"
        for p in params
    ]


def rules(model: str, all_rules: tuple[Rule, ...]) -> list[str]:
    """The rules across this model's parameters, as a paragraph (empty if none)."""
    mine = [r for r in all_rules if r.argument.startswith(f"{model}.")]
    if not mine:
        return []
    text = "; ".join(f"`{r.argument}` {r.doc}" for r in mine)
    return ["", f"Across parameters (checked on every directed link, else `invalid_args`): {text}."]
