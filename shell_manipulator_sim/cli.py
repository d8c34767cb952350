"""`shell-manipulator`: the offline entry point. Each subcommand lives in commands/<name>.py with
`HELP`, `add_arguments(parser)` and `run(args) -> int`; heavy imports happen inside `run`."""
from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .errors import SimulationError, UserError

# subcommand -> module. A command is listed once it is implemented.
COMMANDS: dict[str, str] = {
    "topics": "shell_manipulator_sim.commands.topics",
    "params": "shell_manipulator_sim.commands.params",
    "import": "shell_manipulator_sim.commands.import_",
    "emulate": "shell_manipulator_sim.commands.emulate",
    "info": "shell_manipulator_sim.commands.info",
    "compare": "shell_manipulator_sim.commands.compare",
    "play": "shell_manipulator_sim.commands.play",
    "identify-friction": "shell_manipulator_sim.commands.identify_friction",
    "simulate": "shell_manipulator_sim.commands.simulate",
    "study": "shell_manipulator_sim.commands.study",
    "refine": "shell_manipulator_sim.commands.refine",
    "diagnose": "shell_manipulator_sim.commands.diagnose",
    "reindex": "shell_manipulator_sim.commands.reindex",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="shell-manipulator",
        description="Hydraulic shell-manipulator rig emulator: simulate, compare with rig data, identify, refine.")
    parser.add_argument("--version", action="version", version=f"shell-manipulator {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        command = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except SimulationError as exc:
        print(f"error: simulation failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader went away (`... | head -1`): nothing more to say; keep the interpreter's final flush of
        # stdout from raising again at exit
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
