"""
One executable, several tools: ``PROG NAME [ARGS...]`` runs the tool NAME's ``main(ARGS)``.

A tool's module is imported only when it is run (many import torch), so ``PROG --help``
lists the subcommands at once; ``PROG NAME --help`` is the tool's own help.
"""

import argparse
import importlib
import sys


def dispatch(prog, description, commands, argv=None):
    """
    Run the subcommand named first in ``argv``; return its exit status.

    :param commands: ``{name: (module, one line of what it does)}``, in the order listed.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    width = max(map(len, commands))
    listing = '\n'.join(f'  {name:<{width}}  {text}' for name, (_, text) in commands.items())
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawTextHelpFormatter,
        usage=f'{prog} COMMAND [ARGUMENTS ...]',
        epilog=f'commands:\n{listing}\n\n{prog} COMMAND --help: the arguments of COMMAND')
    if not argv or argv[0] in ('-h', '--help'):
        parser.print_help()
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in commands:
        parser.error(f'unknown command {name!r} (known: {", ".join(commands)})')
    module = importlib.import_module(commands[name][0])
    sys.argv = [f'{prog} {name}', *rest]  # argparse's prog: "PROG NAME"
    return module.main(rest)
