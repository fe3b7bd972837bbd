"""An ArgumentParser that also reads its arguments from ``@FILE``, for sets of run dirs."""

from __future__ import annotations

import argparse
from typing import Any

RUN_DIRS_HELP = "run dirs, or @FILE: a file of them, one per line, # comments"


class ListFileParser(argparse.ArgumentParser):
    """Takes ``@FILE`` anywhere in the arguments: the file's lines, one argument each, blank
    lines and ``#`` comments skipped. A set of run dirs kept in a file is named once and
    extended by a line; paths are read relative to the directory the command runs in."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, fromfile_prefix_chars="@", **kwargs)

    def convert_arg_line_to_args(self, arg_line: str) -> list[str]:
        arg = arg_line.split("#", 1)[0].strip()
        return [arg] if arg else []
