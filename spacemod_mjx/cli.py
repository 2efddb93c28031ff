"""The ``spacemod`` command.

Each sub-command is a frozen dataclass whose fields are the flags; tyro builds
the parser from those same dataclasses, including the nested configs, so a
flag exists exactly where the code reads it. User errors end in one line on
stderr and exit code 2.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import sys
from pathlib import Path
from typing import Annotated

import tyro

from spacemod_mjx.config import GenomeConfig, MorphologyConfig

USER_ERROR = 2


class UserError(Exception):
    """Bad input from the user; printed as one line, exit code 2."""


@dataclasses.dataclass(frozen=True)
class Validate:
    """Check a genome file against every rule and summarise its body."""

    file: Annotated[Path, tyro.conf.Positional]
    """Genome file, ``spacemod-genome/1`` or ``paper-FED`` JSON."""
    json: bool = False
    """Print the summary as one JSON object instead of text."""
    genome: GenomeConfig = GenomeConfig()
    morphology: MorphologyConfig = MorphologyConfig()

    def run(self) -> int:
        from spacemod_mjx import summary
        from spacemod_mjx.genome_json import GenomeError, load

        try:
            g = load(self.file, self.genome)
        except GenomeError as e:
            raise UserError(str(e)) from None
        info = summary.summarise(g, self.morphology)
        print(json.dumps(info) if self.json else summary.format_text(info, str(self.file)))
        return 0


COMMANDS = {
    "validate": Validate,
}


def _one_line(panel: str) -> str:
    """tyro reports a bad flag as a boxed panel; keep its sentences, on one line."""
    keep = []
    for line in panel.splitlines():
        text = line.strip().strip("╭╮╰╯│").strip()
        if not text or set(text) <= set("─ ") or text.startswith("For full helptext"):
            continue
        keep.append(text)
    text = " ".join(keep[1:] if len(keep) > 1 else keep)
    text = text.replace("__tyro-dummy-inner__.", "")
    # The panel repeats the flag's help text after the error itself.
    text = re.split(r"Argument helptext:|For full helptext", text)[0]
    return re.sub(r"\s+", " ", text).strip()


def parse(args: list[str]):
    """Flags -> a sub-command dataclass, or UserError with one line."""
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            return tyro.extras.subcommand_cli_from_dict(COMMANDS, prog="spacemod", args=args)
    except SystemExit as e:
        if e.code in (0, None):
            raise
        raise UserError(f"{_one_line(captured.getvalue())} (see spacemod --help)") from None


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    try:
        return parse(args).run()
    except UserError as e:
        print(f"spacemod: error: {e}", file=sys.stderr)
        return USER_ERROR


if __name__ == "__main__":
    sys.exit(main())
