"""The `bps` command line: the usage, the dispatch to `bps.commands` and the one place
errors become messages and exit statuses."""

from __future__ import annotations

import difflib
import logging
import sys
from collections.abc import Callable

from bps.commands.grid import _landscape, _report, _sweep
from bps.commands.inspecting import _evaluate, _export, _list, _plot, _show
from bps.commands.running import _rerun, _resume, _run
from bps.errors import BPSError
from bps.run.files import FULL
from bps.run.runner import RunInterrupted
from bps.run.sweep import SweepInterrupted

USAGE = """usage: bps COMMAND ...

commands:
  run METHOD TASK [options]   run a method on a task (`bps run METHOD TASK --help` for options)
  resume RUN_DIR              continue an interrupted run with the options stored in its folder
  rerun RUN_DIR [--out DIR]   repeat a run from its folder alone, and check the numbers match
  list                        methods, tasks and presets
  show RUN_DIR                what a run folder holds: method, task, budget, best return, times
  evaluate RUN_DIR            fresh episodes of a run's final and best policy (--video FILE.mp4)
  export RUN_DIR --out FILE   the best policy as a controller: FILE.onnx, FILE.npz or FILE.json
  plot RUN_DIR...             learning curves (mean ± 68% band over seeds) as PNG
  sweep --methods ... --tasks ... --seeds N [--first-seed S] --out DIR [-- run options]
                              a grid of runs on a local pool or a Ray cluster (resumable)
  report DIR... [--out DIR]   results table (Markdown, CSV) and figures from run folders
  landscape [--out FILE]      Fig. 1: runs a short ABS on Pendulum and draws its acquisition landscape
  help [COMMAND]              this text, or a command's options

options: --version, --help. Documentation: docs/README.md in the repository.
"""


def _help(argv: list[str]) -> None:
    if argv and argv[0] in COMMANDS and argv[0] != "help":
        COMMANDS[argv[0]]([*argv[1:], "--help"])
        return
    if argv:
        raise BPSError(_unknown(argv[0]))
    print(USAGE, end="")


COMMANDS: dict[str, Callable[[list[str]], None]] = {
    "run": _run, "resume": _resume, "rerun": _rerun, "list": _list, "show": _show,
    "evaluate": _evaluate, "export": _export, "plot": _plot, "sweep": _sweep, "report": _report,
    "landscape": _landscape, "help": _help}


ALIASES = {"train": "run", "fit": "run", "eval": "evaluate", "test": "evaluate", "video": "evaluate",
           "deploy": "export", "save": "export", "onnx": "export",
           "info": "show", "status": "show", "summary": "show", "ls": "list", "curves": "plot",
           "table": "report"}
"""Words that other tools use for BPS's commands: only for the did-you-mean of an unknown one."""


def _unknown(command: str) -> str:
    close = difflib.get_close_matches(command, [*COMMANDS, *ALIASES], n=1)
    hint = f" Did you mean '{ALIASES.get(close[0], close[0])}'?" if close else ""
    return (f"Unknown command {command!r}.{hint} The commands are {', '.join(COMMANDS)} "
            "(`bps --help` describes them).")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        return 0
    if argv[0] in ("-V", "--version"):
        from bps import __version__

        print(f"bps {__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"error: {_unknown(argv[0])}", file=sys.stderr)
        return 2
    try:
        COMMANDS[argv[0]](argv[1:])
    except (SweepInterrupted, RunInterrupted) as e:
        print(str(e), file=sys.stderr)
        return 130
    except BPSError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the output was piped into `head` or the like: nothing to say
        sys.stderr.close()
        return 0
    except OSError as e:  # a path the user named: missing, read-only, a file for a folder
        where = f" {e.filename}" if e.filename else ""
        if e.errno in FULL:  # a disk that filled up while BPS wrote (the system names no file)
            print(f"error: cannot write{where}: {e.strerror} ({FULL[e.errno]}). Free space on "
                  "that disk, or choose a path on another one.", file=sys.stderr)
            return 1
        print(f"error: cannot use{where}: {e.strerror or e}. Check that the path exists, is of "
              "the kind asked for (file or folder) and that you may write there; or choose "
              "another path.", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

