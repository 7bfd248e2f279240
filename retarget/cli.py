"""The ``retarget`` command line: a thin click layer over the library.

Every user-caused error is a :class:`retarget.errors.RetargetError`: it is printed on one line
(``error: ...``) and the command exits with status 2, leaving no partial output. Bugs keep their
traceback.
"""

from __future__ import annotations

import functools
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from retarget.defaults import DEFAULT_DEVIATION_COST
from retarget.errors import RetargetError

F = TypeVar("F", bound=Callable[..., Any])

#: Exit status for a user error (bad input, bad option).
EXIT_USAGE = 2
#: Exit status of a run that missed a hard task (feet off their targets, under the ground, or a
#: level-1 fallback); its outputs and report are written.
EXIT_HARD_TASK_FAILED = 3
#: Exit status when a writer failed: the other outputs and the report were written.
EXIT_INCOMPLETE = 1


def _user_errors(func: F) -> F:
    """Turn ``RetargetError`` into a one-line message and exit status 2; Ctrl-C into status 130."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from retarget.writers.atomic import TerminatedError

        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _terminate)
        try:
            return func(*args, **kwargs)
        except RetargetError as e:
            if type(e).__name__ == "OutputsIncompleteError":  # not imported: numpy at start-up
                click.echo(f"error: {e}", err=True)
                sys.exit(EXIT_INCOMPLETE)
            click.echo(f"error: {e}", err=True)
            sys.exit(EXIT_USAGE)
        except KeyboardInterrupt:
            click.echo("interrupted: no partial output was left", err=True)
            sys.exit(130)
        except TerminatedError:
            click.echo("terminated: no partial output was left", err=True)
            sys.exit(143)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    return wrapper  # type: ignore[return-value]


def _terminate(signum: int, frame: Any) -> None:
    """SIGTERM during a command: unwind like Ctrl-C (outputs are removed), exit 143."""
    from retarget.writers.atomic import TerminatedError

    raise TerminatedError(128 + signum)


def _formats(value: str) -> tuple[str, ...]:
    """The ``--format`` list, checked (``retarget.writers.outputs.parse_format``)."""
    from retarget.errors import ConfigurationError
    from retarget.writers.outputs import parse_formats

    chosen = tuple(f.strip().lower() for f in value.split(",") if f.strip())
    try:
        parse_formats(chosen)
    except ConfigurationError as error:
        raise click.BadParameter(str(error)) from error
    return chosen


def _print_version(context: click.Context, _parameter: click.Parameter, value: bool) -> None:
    """``--version``: the installed package's version (read only when asked for)."""
    if not value or context.resilient_parsing:
        return
    from retarget import __version__

    click.echo(f"retarget, version {__version__}")
    context.exit()


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option(
    "--version",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=_print_version,
    help="Show the version and exit.",
)
def main() -> None:
    """Retarget human motion capture (BVH) onto humanoid robots (URDF).

    Time-space decoupled prioritized IK: the robot follows the performer's path exactly and slows
    down only where its joint limits demand.
    """


def _run_options(func: F) -> F:
    """Options shared by ``run`` and ``batch``."""
    decorators = [
        click.option(
            "--robot",
            "robot",
            default="jvrc1",
            show_default=True,
            help="Shipped robot name (see `retarget robots`) or path to a URDF.",
        ),
        click.option(
            "--method",
            type=click.Choice(["decoupled", "conventional"]),
            default="decoupled",
            show_default=True,
            help="decoupled: eq. (7), T free; conventional: eq. (6), fixed T.",
        ),
        click.option(
            "--solver", "qp_solver", default="daqp", show_default=True, help="QP backend."
        ),
        click.option(
            "--output-period",
            "--control-period",
            "output_period",
            type=float,
            default=None,
            help="The solver's grid T_s [s] (default: the robot's control period); the MCAP has "
            "every sample of it, the CSV rows on a multiple of it (see --format).",
        ),
        click.option(
            "--velocity-scale",
            type=float,
            default=1.0,
            show_default=True,
            help="Derate every velocity limit by this factor (0 < s <= 1).",
        ),
        click.option(
            "--as-fast-as-possible",
            is_flag=True,
            help="ε = T_s: move as fast as the limits allow instead of at the performer's pace.",
        ),
        click.option(
            "--deviation-cost",
            type=float,
            default=DEFAULT_DEVIATION_COST,
            show_default=True,
            help="α/β: cost of leaving the soft tasks' path relative to slowing down "
            "(high: slow down rather than deviate).",
        ),
        click.option("--units", default=None, help="Override BVH units: m, cm, mm, inch, cmu."),
        click.option("--up-axis", default=None, help="Override BVH up axis: y or z."),
        click.option(
            "--mapping",
            "mapping_file",
            type=click.Path(path_type=Path),
            default=None,
            help="TOML file: semantic body -> BVH joint name.",
        ),
        click.option(
            "--format",
            "formats",
            default="csv,mcap,rrd",
            show_default=True,
            help="Comma-separated outputs: csv, mcap, rrd (the report is always written). The "
            "CSV has a row every 20 ms (the multiple of the control period nearest 50 Hz; "
            "csv:HZ for another rate, csv:all for every control period), the MCAP every "
            "control period. The recording shows the robot, performer and targets at 25 Hz and "
            "the plots at 5 Hz (each 0.2 s at its peak); rrd:HZ for both at HZ, rrd:all for "
            "every sample.",
        ),
    ]
    for decorator in reversed(decorators):
        func = decorator(func)
    return func


def _output_dir_option(**settings: Any) -> Callable[[F], F]:
    """The ``-o/--output`` option, the directory written to (``output_dir``), with ``settings``
    (``default``, ``required``, ``help``, ...) for ``click.option``."""
    return click.option("-o", "--output", "output_dir", type=click.Path(path_type=Path), **settings)


@main.command()
@click.argument("clip", type=click.Path(path_type=Path))
@_run_options
@click.option("--start", default=None, help="First frame (e.g. 120) or time (e.g. 4.5s).")
@click.option("--end", default=None, help="Last frame (exclusive) or time.")
@_output_dir_option(help="Output directory (default: ./retarget-out/<clip>/).")
@click.option("--quiet", is_flag=True, help="No progress bar or summary.")
@_user_errors
def run(
    clip: Path,
    output_dir: Path | None,
    quiet: bool,
    start: str | None,
    end: str | None,
    formats: str,
    **options: Any,
) -> None:
    """Retarget one BVH CLIP onto a robot and write CSV, MCAP, rerun recording and report.

    \b
    Exit status: 0 done; 1 a writer failed (the other outputs and the report are written; the
    error names it); 2 bad input or options (nothing written); 3 done and written, but a
    hard task failed: the feet off their targets by more than 0.1 mm, more than 5 mm under the
    ground, or a level-1 fallback (the summary and the report's hard_tasks name the frames).
    """
    from retarget.pipeline import RunOptions, run_clip

    opts = RunOptions.from_cli(start=start, end=end, **options)
    out = output_dir if output_dir is not None else Path("retarget-out") / clip.stem
    result = run_clip(clip, out, opts, formats=_formats(formats), verbose=not quiet)
    if not quiet:
        click.echo(result.summary)
    if not result.hard_tasks.met:
        click.echo(f"error: {clip.name}: {result.hard_tasks.describe()}", err=True)
        sys.exit(EXIT_HARD_TASK_FAILED)


@main.command()
@click.argument("mocap_dir", type=click.Path(path_type=Path))
@_run_options
@_output_dir_option(required=True, help="Output directory (mirrors the input folder layout).")
@click.option("-j", "--jobs", type=int, default=None, help="Worker processes (default: all cores).")
@click.option("--engine", type=click.Choice(["local", "ray"]), default="local", show_default=True)
@click.option("--address", default=None, help="Ray cluster address (with --engine ray).")
@click.option(
    "--timeout",
    type=float,
    default=None,
    metavar="SECONDS",
    help="Per-clip time limit; a clip over it fails and writes nothing (default: none).",
)
@_user_errors
def batch(
    mocap_dir: Path,
    output_dir: Path,
    jobs: int | None,
    engine: str,
    address: str | None,
    timeout: float | None,
    formats: str,
    **options: Any,
) -> None:
    """Retarget every clip under MOCAP_DIR (resumable; exit 1 if some clips failed, a clip whose
    hard tasks failed included: its outputs are written, its row says what failed where)."""
    chosen = _formats(formats)
    if engine == "local":
        from retarget.batch.local import start_worker_server

        start_worker_server(chosen)  # the workers' imports overlap the robot loading below
    from retarget.batch import run_batch
    from retarget.pipeline import RunOptions

    opts = RunOptions.from_cli(start=None, end=None, **options)
    summary = run_batch(
        mocap_dir,
        output_dir,
        opts,
        formats=chosen,
        jobs=jobs,
        engine=engine,
        address=address,
        timeout=timeout,
    )
    click.echo(summary.text)
    sys.exit(0 if summary.all_succeeded else 1)


@main.command()
@click.argument("target")
@click.option("--units", default=None, help="Override BVH units (for a clip).")
@click.option("--up-axis", default=None, help="Override BVH up axis (for a clip).")
@click.option("--mapping", "mapping_file", type=click.Path(path_type=Path), default=None)
@_user_errors
def inspect(target: str, units: str | None, up_axis: str | None, mapping_file: Path | None) -> None:
    """Describe a BVH clip (TARGET.bvh) or a robot (a shipped name or a URDF path)."""
    if target.lower().endswith(".bvh") or Path(target).is_dir():
        from retarget.mocap.summary import describe_clip

        click.echo(
            describe_clip(Path(target), units=units, up_axis=up_axis, mapping_file=mapping_file)
        )
    else:
        from retarget.robot import describe_robot

        click.echo(describe_robot(target))


@main.command()
@_user_errors
def robots() -> None:
    """List the shipped robots."""
    click.echo(shipped_robots_text())


#: The robot used when ``--robot`` is not given (``retarget.robot.DEFAULT_ROBOT``; a test checks).
DEFAULT_ROBOT = "jvrc1"


def shipped_robots_text() -> str:
    """The text of ``retarget robots``, read from the settings files' ``description`` and ``urdf``
    keys without importing numpy or pinocchio (a start-up under 0.3 s).

    The same text as ``retarget.robot.list_robots`` (a test compares them); any settings file this
    light reading cannot take (not TOML, keys missing or not strings) is left to that function,
    which says what is wrong.
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib

    from retarget.paths import robots_dir

    directory = robots_dir()
    lines = []
    for settings_path in sorted(directory.glob("*/retarget.toml")) if directory.is_dir() else []:
        name = settings_path.parent.name
        try:
            data = tomllib.loads(settings_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            data = {}
        description, urdf = data.get("description", ""), data.get("urdf")
        if not isinstance(description, str) or not isinstance(urdf, str):
            from retarget.robot import list_robots

            return list_robots()
        resolved = (settings_path.parent / urdf).resolve()
        try:
            shown = str(resolved.relative_to(directory.parent))
        except ValueError:
            shown = str(resolved)
        mark = " (default)" if name == DEFAULT_ROBOT else ""
        lines.append(f"{name}{mark}: {description or '-'} [{shown}]")
    if not lines:
        return f"no shipped robots found in {directory}"
    lines.append("Any other robot: --robot path/to/robot.urdf (see `retarget inspect PATH`).")
    return "\n".join(lines)


@main.command()
@_output_dir_option(default=Path("paper-out"), show_default=True)
@_user_errors
def paper(output_dir: Path) -> None:
    """Reproduce the paper's Scenarios 1-4 on the planar 4-DoF arm."""
    from retarget.paper import run_scenarios

    run_scenarios(output_dir, report=click.echo)


@main.command()
@click.argument("recording", type=click.Path(path_type=Path))
@_user_errors
def view(recording: Path) -> None:
    """Open a .rrd RECORDING in the rerun viewer."""
    from retarget.writers.rerun import view as view_recording

    view_recording(recording)


if __name__ == "__main__":  # pragma: no cover
    main()
