"""The command line, ``monolithic-fsi COMMAND ...``: one module per command, each with
``register(subparsers)``; this layer alone parses arguments and prints reports.

Results go to stdout and files, progress and errors to stderr. Exit codes: 0 success, 2 bad input
(scene, mesh, parameter: nothing was computed), 3 a solver that failed, 4 the operating system
refused a read or write (a full disk, a permission: one ``error:`` line, no set left half
written), 130 interrupted (Ctrl-C), 141 the reader of stdout or stderr went away (``| head``: a
quiet end), 143 terminated (SIGTERM). Everything after a lone ``--`` is handed to PETSc (e.g.
``-- -snes_type qn -snes_monitor``).

``main(argv)`` returns the exit code (the tests call it in their process); ``console()``, the
command itself, makes the process behave as a Unix command (``unix_process``: signals and pipes),
runs ``main`` and ends the process (``end_process``).
"""
from __future__ import annotations

import argparse
import errno
import os
import sys
import warnings
from contextlib import contextmanager
from typing import NoReturn

from ..foundation.errors import InputError, IntegrityWarning, SolverError, Terminated
from . import cache, calibrate, closure, compare, dynamics, mesh, run, scene, sweep, tradeoff, validate

EXIT_INPUT, EXIT_SOLVER, EXIT_SYSTEM, EXIT_INTERRUPTED = 2, 3, 4, 130
EXIT_PIPE, EXIT_TERMINATED = 128 + 13, 128 + 15  # (128 + the signal: what a shell reports for SIGPIPE, SIGTERM)
COMMANDS = (scene, run, compare, mesh, validate, tradeoff, sweep, calibrate, dynamics, cache, closure)
# The module that registers a command whose start-up time matters: a command line naming it builds
# the parser of that module alone (registering the others imports their studies for their
# defaults: docs/speed.md). Only a hint: a command not listed here, or one its module no longer
# registers, gets the whole parser.
MODULE_OF = {"run": run}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of ``command`` alone where MODULE_OF knows its module."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="monolithic-fsi",
        description="Flow-induced collapse of the pharyngeal airway: RNSP flow in slices, 3D linear-elastic "
                    "latex wall (scikit-fem), coupled by the paper's segregated scheme or PETSc SNES.",
        epilog="Exit codes: 0 ok, 2 bad input, 3 solver failure, 4 a read or write refused by the system (disk "
               "full), 130 interrupted, 141 output pipe closed, 143 terminated. Arguments after '--' go to PETSc.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (MODULE_OF[command],) if command in MODULE_OF else COMMANDS:
        module.register(sub)
    if command in MODULE_OF and command not in sub.choices:
        return build_parser()
    return parser


@contextmanager
def _warning_lines():
    """The package's own warnings (IntegrityWarning: stored data not used) shown as one
    ``warning:`` line on stderr each, like the commands' other warnings; other warnings as Python
    formats them. (The format is swapped, not the display: a caller that records warnings still
    gets them.)"""
    formats = warnings.formatwarning

    def form(message, category, filename, lineno, line=None):
        if issubclass(category, IntegrityWarning):
            return f"warning: {message}\n"
        return formats(message, category, filename, lineno, line)

    warnings.formatwarning = form
    try:
        yield
    finally:
        warnings.formatwarning = formats


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    petsc_args: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, petsc_args = argv[:cut], argv[cut + 1:]
    try:
        args = build_parser(argv[0] if argv else None).parse_args(argv)
        with _warning_lines():
            return args.func(args, petsc_args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except SolverError as exc:
        print(f"solver failure: {exc}", file=sys.stderr)
        if exc.reason:
            print(f"  reason: {exc.reason}", file=sys.stderr)
        if exc.history:
            print("  residual history: " + ", ".join(f"{r:.3e}" for r in exc.history), file=sys.stderr)
        return EXIT_SOLVER
    except Terminated:
        print("terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader of stdout or stderr went away (`| head`): stop, say nothing
        return EXIT_PIPE
    except OSError as exc:
        print(f"error: {os_error_text(exc)}; the command stopped there (a result set is replaced whole or not at "
              "all: none was left half written)", file=sys.stderr)
        return EXIT_SYSTEM


def os_error_text(exc: OSError) -> str:
    """An operating-system error (a full disk, a permission) in words: the file(s), what failed,
    the errno's name, e.g. ``'out/x.json': No space left on device (ENOSPC)``."""
    text = exc.strerror or str(exc)
    name = errno.errorcode.get(exc.errno) if isinstance(exc.errno, int) else None
    if name:
        text += f" ({name})"
    files = [f"'{f}'" for f in (exc.filename, getattr(exc, "filename2", None)) if f]
    return f"{' and '.join(files)}: {text}" if files else text


def unix_process() -> None:
    """Make this process, a command, behave as Unix commands do with signals and pipes.

    * PETSc installs no signal handler (``-no_signal_handler`` added to PETSC_OPTIONS, which PETSc
      reads when it is initialized, here and in the worker processes started from here). PETSc's
      own handler would catch SIGTERM, SIGPIPE, SIGSEGV and others with a message and an abort
      (exit 134), taking the signals from Python.
    * SIGTERM (``kill``, a batch system's end of the allocation) raises ``Terminated`` in the main
      thread: every ``finally`` runs (a result set being written is discarded: FileSet), then the
      command exits 143. A second SIGTERM during that cleanup is ignored.
    * SIGPIPE stays ignored, as Python sets it: a write to a pipe whose reader is gone raises
      BrokenPipeError, with which the command stops quietly (exit 141; ``console``).
    """
    import signal

    options = os.environ.get("PETSC_OPTIONS", "")
    if "-no_signal_handler" not in options.split():
        os.environ["PETSC_OPTIONS"] = f"{options} -no_signal_handler".strip()

    def terminate(signum, frame):
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated(f"signal {signum}")

    signal.signal(signal.SIGTERM, terminate)


def console() -> None:
    """``monolithic-fsi`` and ``python -m monolithic_fsi``: ``unix_process``, ``main()``, then
    ``end_process`` with its exit code. An exception that ``main`` does not turn into an exit code
    (a bug: its traceback, exit 1) and argparse's own exits (``--help``, a bad option: after their
    output is flushed) end the usual way."""
    unix_process()
    try:
        code = main()
    except SystemExit as exc:  # argparse's (an int): its text may still be in the buffer of a closed pipe
        if exc.code is not None and not isinstance(exc.code, int):
            raise
        code = exc.code
    except BrokenPipeError:  # (while main reported an error on a closed stderr)
        code = EXIT_PIPE
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the command is done: a SIGTERM now just ends the process
    end_process(flush_streams(0 if code is None else int(code)))


def flush_streams(code: int) -> int:
    """Flush stdout and stderr before the process ends, so that a failure shows as an exit code,
    not as Python's "Exception ignored" at its exit: a reader that went away (or had gone when
    ``main`` returned ``EXIT_PIPE``) is exit 141, silently; another error of the system (stdout
    redirected to a full disk) one ``error:`` line and exit 4. The streams that failed are then
    pointed at /dev/null, so that nothing fails again at the interpreter's end."""
    failed = code == EXIT_PIPE
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:
            failed, code = True, code or EXIT_PIPE
        except OSError as exc:
            _silence(stream)
            try:
                name = "output" if stream is sys.stdout else "error"
                print(f"error: the standard {name} could not be written: {os_error_text(exc)}", file=sys.stderr)
                sys.stderr.flush()
            except OSError:
                pass
            code = code or EXIT_SYSTEM
    if failed:
        _silence(sys.stdout)
        _silence(sys.stderr)
    return code


def _silence(stream) -> None:
    """Point the file descriptor of ``stream`` at /dev/null (what is left in its buffer goes there)."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


def end_process(code: int) -> NoReturn:
    """End the process with ``code`` the usual way (``sys.exit``), its last garbage collections
    made cheap.

    The interpreter's normal end does everything that still has to happen: it joins the
    non-daemon threads, runs the ``atexit`` handlers (logging's flush, weakref finalizers such
    as temporary directories, Dask's and multiprocessing's cleanup, PETSc's pre-finalize),
    flushes stdout and stderr (exit code 120 if that fails), and runs PetscFinalize after the
    modules are cleared (PETSC_OPTIONS such as -log_view print there). What made it slow after a
    run is the collector: its full collections at shutdown traverse every object the run's
    libraries made (numba's and LLVM's registries, SciPy's). ``gc.freeze`` moves those objects to
    the permanent generation, which no collection visits; the objects are still released as the
    modules are cleared (docs/speed.md measures both). Nothing is computed after this, so the
    frozen objects change no result.
    """
    import gc

    gc.freeze()
    sys.exit(code)
