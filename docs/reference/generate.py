"""Write the generated reference pages from the program itself: ``cli.md`` from each command's
``--help``, ``recipe.md`` from the recipe model. Run ``python docs/reference/generate.py`` after
changing either; ``tests/test_docs.py`` fails while a page is out of date.

Plug-ins are left out (``COLLECTOR_NO_PLUGINS``): the pages describe collector itself.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from collector.io.registry import NO_PLUGINS

HERE = Path(__file__).resolve().parent


def cli_page() -> str:
    """Each command's ``--help``, as a fresh ``collector`` process prints it (the option lists
    are built from the registries when the CLI is imported, so never in a process that has
    imported it with plug-ins)."""
    import subprocess

    env = os.environ | {"COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1", NO_PLUGINS: "1"}

    def help_of(*command: str) -> str:
        done = subprocess.run([sys.executable, "-m", "collector", *command, "--help"], env=env,
                              capture_output=True, text=True, check=True)  # fmt: skip
        return done.stdout.rstrip() + "\n"

    from collector.cli import app  # the names only: the help comes from a fresh process

    commands = [c.name or c.callback.__name__ for c in app.registered_commands if not c.hidden]
    parts = [
        "# Command-line reference\n",
        "Generated from the program's own `--help` by `docs/reference/generate.py`; the exit\n"
        "codes, verdicts and what each option does in depth are in [commands.md](commands.md).\n",
        "## collector\n",
        f"```\n{help_of()}```\n",
    ]
    for name in commands:
        parts += [f"## collector {name}\n", f"```\n{help_of(name)}```\n"]
    return "\n".join(parts)


def recipe_page() -> str:
    from collector.model.recipe import CheckSettings, ResampleSettings, StreamRates

    parts = [
        "# Recipe reference\n",
        "Generated from the recipe model (`collector.model.recipe`) by `docs/reference/"
        "generate.py`. A recipe is a TOML file: the shipped ones are `pipelines/<layout>.toml`,\n"
        "and `--recipe FILE` takes another. Every key has the default below unless the recipe\n"
        "sets it; `[rates]` states the nominal rate of each stream the recorder writes.\n",
    ]
    for table, model in (("rates", StreamRates), ("resample", ResampleSettings),
                         ("checks", CheckSettings)):  # fmt: skip
        parts += [f"## [{table}]\n", "| key | default | meaning |", "|---|---|---|"]
        for key, field in model.model_fields.items():
            default = "required" if field.is_required() else repr(field.default)
            meaning = (field.description or "nominal rate, Hz").replace("|", "\\|")
            parts.append(f"| `{key}` | {default} | {meaning} |")
        parts.append("")
    return "\n".join(parts)


PAGES = {"cli.md": cli_page, "recipe.md": recipe_page}


if __name__ == "__main__":
    for name, page in PAGES.items():
        (HERE / name).write_text(page())
        print(HERE / name, file=sys.stderr)
