"""The ``collector`` command line: parse options, call the library, map errors to exit codes.

Exit codes: 0 success, 1 the data failed a check, 2 bad input or usage. Known errors
(:class:`~collector.core.errors.CollectorError`) print one line on stderr and exit with their code
(2; 1 for :class:`~collector.core.errors.ClockOffsetError`); anything else is a bug and
keeps its traceback. Heavy imports happen inside the commands so ``collector --help`` is instant.
"""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from typer.core import TyperGroup

from collector.core.errors import EXIT_INTERRUPTED
from collector.io.formats import DEFAULT_FORMATS
from collector.io.inputs.base import names as layout_names

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class OneLineErrors(TyperGroup):
    """Usage errors (a bad option value, a missing argument) as one line on stderr, exit 2,
    instead of Click's boxed usage text; Ctrl-C anywhere is exit 130 without a traceback."""

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        from collector.core.errors import printable

        try:
            rv = super().main(
                args, prog_name or "collector", complete_var, standalone_mode=False, **extra
            )
        except typer.TyperException as exc:  # the command line parser's errors (public API)
            ctx = getattr(exc, "ctx", None)
            if ctx is not None and exc.format_message() == ctx.get_help():
                typer.echo(ctx.get_help(), err=True)  # no arguments at all: the help is the answer
                sys.exit(EXIT_BAD_INPUT)
            where = ctx.command_path if ctx is not None else "collector"
            message = printable(" ".join(exc.format_message().split()))
            typer.echo(f"collector: error: {message} (see '{where} --help')", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except KeyboardInterrupt:
            sys.exit(EXIT_INTERRUPTED)
        code = rv if isinstance(rv, int) else EXIT_OK
        if not standalone_mode:
            return code
        sys.exit(code)


app = typer.Typer(
    cls=OneLineErrors,
    name="collector",
    help="Turn phone IMU + ARCore/ARKit/Tango recordings into clean, synchronised training "
    "datasets.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help: metavars like DUMP and HZ, no '<bool>' type column
    context_settings={"help_option_names": ["-h", "--help"]},
)
#: ``--layout`` values, from the input-backend registry (plug-ins included).
LAYOUT_CHOICES = ("auto", *layout_names())

T = TypeVar("T")

Force = Annotated[
    bool, typer.Option("--force", help="Replace an existing output instead of refusing.")
]
Dump = Annotated[
    Path,
    typer.Argument(metavar="DUMP", help="Raw dump folder (one recording).", show_default=False),
]
LayoutOpt = Annotated[
    str,
    typer.Option(
        "--layout",
        metavar="LAYOUT",
        help="Input layout, one of: " + ", ".join(LAYOUT_CHOICES) + " (auto: the registered "
        "input backend that recognises the dump best).",
    ),
]


def _version(value: bool) -> None:
    if value:
        from collector import __version__

        typer.echo(f"collector {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_version,
            is_eager=True,
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:
    """Turn phone IMU + ARCore/ARKit/Tango recordings into clean, synchronised datasets."""


def _guard(fn: Callable[[], T]) -> T:
    """Run ``fn``; a known error becomes one line on stderr and its exit code (2, bad input).

    So does an operating-system error that escaped the library's own handling (a file or folder
    that cannot be read or written is the environment's fault, not a bug). pyarrow builds its
    arrays without importing pandas, which no job needs
    (:func:`~collector.core.imports.arrow_without_pandas`).
    """
    from collector.core.errors import CollectorError, printable
    from collector.core.imports import arrow_without_pandas

    arrow_without_pandas()
    try:
        return fn()
    except CollectorError as exc:
        typer.echo(f"collector: error: {exc.one_line()}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        line = printable(f"{where}{exc.strerror or exc}; check the path, its permissions, the disk")
        typer.echo(f"collector: error: {line}", err=True)
        raise typer.Exit(EXIT_BAD_INPUT) from None


@app.command()
def ingest(
    dump: Dump,
    out: Annotated[
        Path,
        typer.Option("-o", "--out", metavar="REC", help="Canonical recording folder to write."),
    ],
    layout: LayoutOpt = "auto",
    force: Force = False,
) -> None:
    """Parse a raw phone dump into a canonical recording (Parquet per stream + manifest.json).

    Example: collector ingest phone_dump/ -o recordings/walk1
    """
    from collector.app.ingest import ingest as run_ingest
    from collector.app.summary import ingest_summary

    rec = _guard(lambda: run_ingest(dump, out, layout=layout, force=force))
    typer.echo(ingest_summary(rec.manifest, out))


@app.command()
def formats() -> None:
    """List the registered output formats (--formats): name, files, one line each.

    Example: collector formats
    """
    from collector.io.formats.base import registered

    for name, writer in _guard(registered).items():
        typer.echo(f"{name:<10} {', '.join(writer.files):<28} {writer.description}")


@app.command()
def simulate(
    out: Annotated[
        Path, typer.Argument(metavar="OUT", help="Folder to write the simulated raw dump into.")
    ],
    minutes: Annotated[
        float, typer.Option(metavar="M", help="Length of the walk in minutes.", min=0.2)
    ] = 3.0,
    layout: Annotated[
        str,
        typer.Option(
            metavar="LAYOUT",
            help="Recorder to imitate: arcore-android, tango, ios-coremotion or ios-logger "
            "(the simulated ones).",
        ),
    ] = "arcore-android",
    seed: Annotated[
        int, typer.Option(metavar="S", help="Random seed; the same seed gives the same bytes.")
    ] = 0,
    pose_hz: Annotated[
        float | None,
        typer.Option(
            "--pose-hz",
            metavar="HZ",
            help="ARCore or ARKit pose rate (default: the layout recipe's, 30 for ARCore, 60 "
            "for ARKit); Tango uses ~200.",
        ),
    ] = None,
    time_offset_ms: Annotated[
        float | None,
        typer.Option(
            "--time-offset-ms",
            metavar="MS",
            help="Pose clock minus IMU clock, ms (default: +23 ms, the simulator's default, so "
            "that the offset estimate has something to find).",
        ),
    ] = None,
    gap_s: Annotated[
        float,
        typer.Option(
            "--gap-s", metavar="S", help="Length of one tracking gap in the poses, s.", min=0
        ),
    ] = 0.0,
    imu_hz: Annotated[
        float | None,
        typer.Option(
            "--imu-hz",
            metavar="HZ",
            help="Accelerometer and gyroscope rate, Hz (default: the layout recipe's rate, 500 "
            "for arcore-android, 200 for tango).",
            min=50,
        ),
    ] = None,
    motion: Annotated[
        str,
        typer.Option(
            metavar="MOTION",
            help="walk, slow (slow turns, a steady hand) or still (never moves).",
        ),
    ] = "walk",
    clock_drift_ms_per_min: Annotated[
        float,
        typer.Option(
            "--clock-drift-ms-per-min", metavar="MS", help="Pose clock drift, ms per minute."
        ),
    ] = 0.0,
    acce_bias: Annotated[
        float | None,
        typer.Option(
            "--acce-bias",
            metavar="M_S2",
            help="Accelerometer bias per axis, m/s^2, random signs (default: 0.05 to 0.1, "
            "drawn from the seed).",
        ),
    ] = None,
    attitude: Annotated[
        bool,
        typer.Option(
            "--attitude/--no-attitude",
            help="iPhone layouts: write the attitude file (game_rv.txt, Motion.txt) or not.",
        ),
    ] = True,
    force: Force = False,
) -> None:
    """Write a realistic raw dump with known truth (in OUT/truth/) for tests and benchmarks.

    Example: collector simulate sim_walk --minutes 3 --layout arcore-android --seed 1
    """
    from collector.core.files import check_path
    from collector.io.fsutil import check_output
    from collector.io.inputs.base import default_recipe
    from collector.testing import simulate as sim

    def run() -> Any:
        check_path(out, "OUT")
        check_output(out, force=force, ours=lambda p: (p / sim.TRUTH_DIR / "truth.json").is_file())
        if out.exists():
            shutil.rmtree(out)
        offset = sim.DEFAULT_TIME_OFFSET_MS if time_offset_ms is None else time_offset_ms
        rates = default_recipe(layout).rates
        rate = rates.acce if imu_hz is None else imu_hz
        return sim.simulate(
            out,
            minutes=minutes,
            layout=layout,
            seed=seed,
            pose_hz=(rates.pose or 30.0) if pose_hz is None else pose_hz,
            time_offset_ms=offset,
            gap_s=gap_s,
            imu_hz=rate,
            motion=motion,
            clock_drift_ms_per_min=clock_drift_ms_per_min,
            acce_bias=acce_bias,
            attitude=attitude,
        )

    truth = _guard(run)
    from collector.core.timing import NS_PER_MS  # on use: timing imports numpy

    typer.echo(
        f"simulated {truth.minutes:g} min {truth.layout} walk into {out} "
        f"(truth in {out / 'truth'}, time offset {truth.time_offset_ns / NS_PER_MS:+.1f} ms)"
    )


# --- resample / run / build: the options of one job (collector.app.options.JobOptions) -------

SyncHz = Annotated[
    float | None,
    typer.Option(
        "--hz",
        metavar="HZ",
        help="Output grid rate, Hz (default: the recipe's, 200; accepted: 1 to 1000 and at most "
        "4x the IMU rate).",
    ),
]
SyncOffset = Annotated[
    float | None,
    typer.Option(
        "--time-offset",
        metavar="S",
        help="Known clock offset in seconds, pose clock minus IMU clock (positive when pose "
        "stamps run ahead); skips the estimate. Default: estimated from the data.",
    ),
]
SyncSkipFront = Annotated[
    float | None,
    typer.Option(
        "--skip-front",
        metavar="S",
        help="Seconds trimmed at the start of each segment (default: the recipe's, 0).",
    ),
]
SyncSkipEnd = Annotated[
    float | None,
    typer.Option(
        "--skip-end",
        metavar="S",
        help="Seconds trimmed at the end of each segment (default: the recipe's, 0).",
    ),
]
SyncRecipe = Annotated[
    Path | None,
    typer.Option(
        "--recipe",
        metavar="FILE",
        help="Pipeline recipe TOML (default: the shipped recipe of the layout, "
        "pipelines/<layout>.toml).",
    ),
]
SyncFormats = Annotated[
    str,
    typer.Option(
        "--formats",
        metavar="LIST",
        help="Output formats, comma-separated, from the writer registry (ronin: data.hdf5 + "
        "info.json, parquet: data.parquet, imunet: processed/data.csv; 'collector formats' lists "
        "every registered one, plug-ins included).",
    ),
]
SyncNoValidate = Annotated[
    bool,
    typer.Option("--no-validate", help="Do not run 'collector validate' on each folder."),
]
SyncOut = Annotated[
    Path,
    typer.Option(
        "-o",
        "--out",
        metavar="DATASET",
        help="Dataset folder; each recording becomes DATASET/<name>[_s<k>]/.",
    ),
]
DEFAULT_FORMATS_TEXT = ",".join(DEFAULT_FORMATS)


def _job_options(**values: Any) -> Any:
    """The :class:`~collector.app.pipeline.JobOptions` of a command (range-checked: exit 2)."""
    from collector.app.options import JobOptions

    return JobOptions(**values)


def _report_job(job: Any) -> None:
    """Print the job's summary and each folder's verdict; exit 1 when a check failed or, not
    validated, the clock offset is not reliable."""
    typer.echo(job.pipeline.summary())
    if job.reports:  # the checks' text only for a validated job
        from collector.report.page import summary_text

        for folder, report in job.validated():
            typer.echo(summary_text(report, folder))
    if job.failed:
        raise typer.Exit(EXIT_CHECK_FAILED)


@app.command()
def resample(
    recording: Annotated[
        Path,
        typer.Argument(metavar="REC", help="Ingested recording folder (from 'collector ingest')."),
    ],
    out: SyncOut,
    hz: SyncHz = None,
    time_offset: SyncOffset = None,
    skip_front: SyncSkipFront = None,
    skip_end: SyncSkipEnd = None,
    recipe: SyncRecipe = None,
    formats: SyncFormats = DEFAULT_FORMATS_TEXT,
    no_validate: SyncNoValidate = False,
    force: Force = False,
) -> None:
    """Synchronise and resample an ingested recording into compiled recordings, validate them.

    Writes data.hdf5 + info.json (RoNIN), data.parquet, processed/data.csv (IMUNet), sync.json,
    manifest.json and the report into DATASET/<name>/ (DATASET/<name>_s0/, _s1/, ... when gaps
    split it). Exit code 1 when a check failed.

    Example: collector resample recordings/walk1 -o dataset --hz 200
    """

    def job() -> Any:
        options = _job_options(
            recipe=recipe, hz=hz, time_offset_s=time_offset, skip_front_s=skip_front,
            skip_end_s=skip_end, formats=formats, validation=not no_validate, force=force,
        )  # fmt: skip
        from collector.app.pipeline import run_job  # once the options are checked

        return run_job(recording, out, options, ingested=True)

    _report_job(_guard(job))


@app.command()
def run(
    dump: Dump,
    out: SyncOut,
    layout: LayoutOpt = "auto",
    hz: SyncHz = None,
    time_offset: SyncOffset = None,
    skip_front: SyncSkipFront = None,
    skip_end: SyncSkipEnd = None,
    recipe: SyncRecipe = None,
    formats: SyncFormats = DEFAULT_FORMATS_TEXT,
    no_validate: SyncNoValidate = False,
    force: Force = False,
) -> None:
    """Ingest, synchronise, resample, write and validate a raw dump in one go (the main job).

    Exit code 1 when a check failed (the checks use the effective recipe: --hz 100 is judged
    against 100 Hz), also when the data give no clock offset: then no dataset is written, only
    the report (pass --time-offset S when the clocks are known).

    Example: collector run phone_dump/20240829041605 -o dataset
    """

    def job() -> Any:
        options = _job_options(
            layout=layout, recipe=recipe, hz=hz, time_offset_s=time_offset,
            skip_front_s=skip_front, skip_end_s=skip_end, formats=formats,
            validation=not no_validate, force=force,
        )  # fmt: skip
        from collector.app.pipeline import run_job  # once the options are checked

        return run_job(dump, out, options)

    _report_job(_guard(job))


@app.command()
def convert(
    src: Annotated[
        Path,
        typer.Argument(
            metavar="SRC",
            help="A compiled RoNIN-layout folder (data.hdf5 + info.json) or a dataset folder of "
            "them: collector's own or RoNIN's.",
        ),
    ],
    out: Annotated[
        Path,
        typer.Option(
            "-o",
            "--out",
            metavar="DATASET",
            help="Dataset folder to write: DATASET/<folder>/ per source folder, convert.json.",
        ),
    ],
    formats: Annotated[
        str,
        typer.Option(
            "--formats",
            metavar="LIST",
            help="Output formats, comma-separated, any registered writer ('collector formats' "
            "lists them).",
        ),
    ],
    no_validate: Annotated[
        bool,
        typer.Option(
            "--no-validate",
            help="Convert folders that fail a check of 'collector validate' as they are.",
        ),
    ] = False,
    force: Annotated[
        bool,
        typer.Option("--force", help="Replace an earlier output of 'collector convert'."),
    ] = False,
) -> None:
    """Write other formats from an already compiled RoNIN-layout dataset (no raw dumps needed).

    The arrays are taken as they are (no sync or calibration redone); every info.json key or
    file the source lacks is listed in DATASET/convert.json with what it means for the output.
    A folder that fails a check of 'collector validate' is refused (exit code 1).

    Example: collector convert dataset/ -o dataset_tlio --formats tlio,parquet
    """
    from collector.app.convert import convert as run_convert

    result = _guard(
        lambda: run_convert(src, out, formats.split(","), force=force, validation=not no_validate)
    )
    typer.echo(result.summary())


@app.command()
def validate(
    path: Annotated[
        Path,
        typer.Argument(
            metavar="PATH",
            help="Raw dump, ingested recording, compiled recording, or a dataset folder of "
            "compiled recordings.",
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--out",
            metavar="REPORT_DIR",
            help="Folder for report.json and report.html (default: the recording or dataset "
            "folder; ./<dump name>_report for a raw dump, which is never written to).",
        ),
    ] = None,
    recipe: Annotated[
        Path | None,
        typer.Option(
            "--recipe",
            metavar="FILE",
            help="Recipe TOML whose check thresholds and nominal rates apply (default: the "
            "shipped recipe of the layout, pipelines/<layout>.toml).",
        ),
    ] = None,
    force: Annotated[
        bool,
        typer.Option("--force", help="Replace the report of another input in REPORT_DIR."),
    ] = False,
) -> None:
    """Run every quality check, write report.json + report.html, print a summary table.

    Exit code 0 when nothing failed (warnings allowed), 1 when a check failed, 2 for bad input.

    Examples: collector validate phone_dump/ -o reports/walk1 ;
    collector validate dataset/ (one summary page linking every recording's report)
    """
    from collector.app.validate import default_report_dir, detect_kind, validate_path
    from collector.model.report import DatasetReport
    from collector.report.page import dataset_summary_text, summary_text

    def run() -> Any:
        report_dir = out if out is not None else default_report_dir(path, detect_kind(path))
        return validate_path(path, report_dir, recipe, force=force), report_dir

    report, report_dir = _guard(run)
    if isinstance(report, DatasetReport):
        typer.echo(dataset_summary_text(report, report_dir))
    else:
        typer.echo(summary_text(report, report_dir, width=shutil.get_terminal_size().columns))
    if report.status == "fail":
        raise typer.Exit(EXIT_CHECK_FAILED)


class PathOrUrl(str):
    """A path or an fsspec URL, kept as text (a Path would fold a URL's ``//``)."""


PathOrUrl.__name__ = "path|URL"  # what --help shows as its type


@app.command()
def build(
    raw_root: Annotated[
        PathOrUrl,
        typer.Argument(
            metavar="RAW_ROOT",
            parser=PathOrUrl,
            help="Folder searched (at any depth) for raw dumps; with --list, the folder the "
            "listed names are relative to. A path, or an fsspec URL (s3://bucket/raw).",
        ),
    ],
    out: Annotated[
        PathOrUrl,
        typer.Option(
            "-o",
            "--out",
            metavar="DATASET",
            parser=PathOrUrl,
            help="Dataset folder: <name>/ or <name>_s<k>/ per recording, dataset.json, "
            "list_train.txt, list_val.txt, list_test.txt, dataset_summary.txt. A path, or an "
            "fsspec URL (s3://bucket/dataset).",
        ),
    ],
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers", metavar="N", min=1, help="Worker processes (default: the usable cores)."
        ),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            metavar="ADDRESS",
            help="Run the recordings on a Dask cluster: 'local' starts a LocalCluster of "
            "--workers processes, tcp://HOST:8786 uses a running scheduler (default: "
            "$DASK_SCHEDULER_ADDRESS when set, else local worker processes). Needs "
            "pip install 'collector[dask]'.",
        ),
    ] = None,
    list_file: Annotated[
        Path | None,
        typer.Option(
            "--list",
            metavar="FILE",
            help="RoNIN-style list of the recordings to build: 'name[,type]' per line, '#' "
            "comments (default: every dump found under RAW_ROOT).",
        ),
    ] = None,
    split: Annotated[
        str,
        typer.Option(
            "--split",
            metavar="F,F,F",
            help="Train,val,test fractions; drawn per source recording, so the segments of one "
            "walk never land in two splits.",
        ),
    ] = "0.8,0.1,0.1",
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            metavar="S",
            help="Seed of the split draw; adding recordings never moves existing ones.",
        ),
    ] = 0,
    layout: LayoutOpt = "auto",
    hz: SyncHz = None,
    time_offset: SyncOffset = None,
    skip_front: SyncSkipFront = None,
    skip_end: SyncSkipEnd = None,
    recipe: SyncRecipe = None,
    formats: SyncFormats = DEFAULT_FORMATS_TEXT,
    no_validate: SyncNoValidate = False,
    force: Annotated[
        bool, typer.Option("--force", help="Rebuild every recording, also those up to date.")
    ] = False,
    quiet: Annotated[
        bool,
        typer.Option("--quiet", "-q", help="One plain line per event instead of the progress bar."),
    ] = False,
) -> None:
    """Build a whole dataset: every recording through 'collector run', in parallel.

    Resumable: recordings whose outputs are up to date (same input content, settings and tool
    version) are skipped; a killed build resumes where it stopped. A bad recording is recorded
    in dataset.json with its reason and the others still build. Exit code 0 when every
    recording compiled (and none failed validation), 1 otherwise, 2 for bad arguments. The
    job options (--layout, --recipe, --hz, ...) are those of 'collector run', for every
    recording.

    Examples: collector build raw/ -o dataset --workers 4 ;
    collector build raw/ -o dataset --list lists/all.txt --split 0.7,0.15,0.15 --seed 1
    """
    from collector.app.build.stop import Stopped, stopping_on_signals
    from collector.io.store import is_remote, local_path

    def run() -> Any:
        from collector.app.build.runtime import start_for_new_folder

        engine = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
        if engine is None and not (is_remote(raw_root) or is_remote(out)):  # first
            start_for_new_folder(
                local_path(raw_root), local_path(out), formats, validation=not no_validate
            )
        from collector.app.build import build_dataset, parse_split
        from collector.app.progress import make_progress

        options = _job_options(
            layout=layout, recipe=recipe, hz=hz, time_offset_s=time_offset,
            skip_front_s=skip_front, skip_end_s=skip_end, formats=formats,
            validation=not no_validate, force=force,
        )  # fmt: skip
        return build_dataset(
            raw_root, out, options, workers=workers, list_file=list_file,
            split=parse_split(split), seed=seed,
            progress=make_progress(sys.stderr, quiet=quiet), scheduler=engine,
        )  # fmt: skip

    try:
        with stopping_on_signals():
            result = _guard(run)
    except KeyboardInterrupt as exc:
        what = f"stopped by {exc.signal_name}" if isinstance(exc, Stopped) else "interrupted"
        index = local_path(out) / "dataset.json"  # (by name: the build's modules may be unloaded)
        if is_remote(out):
            told = "dataset.json records what finished, the same command resumes"
        elif index.is_file():  # this build's, or an earlier one's that it had not replaced yet
            told = f"{index} records what finished, the same command resumes"
        else:
            told = f"nothing was written to {out}"
        typer.echo(f"collector build: {what}; {told}", err=True)
        raise typer.Exit(exc.exit_code if isinstance(exc, Stopped) else EXIT_INTERRUPTED) from None
    typer.echo(result.summary())
    full = result.no_space
    if full is not None:  # the environment's problem, not the recording's: one line, exit 2
        typer.echo(f"collector: error: {full.reason}", err=True)
    elif result.no_dataset:
        typer.echo(
            f"collector: error: none of the {len(result.entries)} recording(s) compiled, so "
            f"{result.dataset_dir} holds no dataset; {result.dataset_dir}/dataset.json records "
            "why each failed",
            err=True,
        )
    if result.exit_code:
        raise typer.Exit(result.exit_code)


def main() -> None:
    """Console-script entry point.

    numpy's RuntimeWarnings (overflow, invalid value) are not shown: the library handles
    non-finite values explicitly, and stderr carries one line per problem. The variable also
    reaches the worker processes of ``collector build``.

    Ctrl-C is ``KeyboardInterrupt`` from here on, exit code 130 (the entry point of
    :mod:`collector.__main__` ends the process with 130 before this point).

    The process leaves through :func:`_leave`, not the interpreter's teardown.
    """
    os.environ["PYTHONWARNINGS"] = "ignore::RuntimeWarning"
    import warnings

    warnings.simplefilter("ignore", RuntimeWarning)
    warnings.showwarning = _plugin_warnings_as_lines(warnings.showwarning)
    try:
        _interrupt_as_keyboard_interrupt()
        app()
        code = EXIT_OK
    except SystemExit as exc:
        code = _exit_status(exc.code)
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    except BaseException:  # a bug: its traceback, as Python would print it
        import traceback

        traceback.print_exc()
        code = EXIT_CHECK_FAILED
    _leave(code)


def _plugin_warnings_as_lines(default: Callable[..., None]) -> Callable[..., None]:
    """``warnings.showwarning`` showing a skipped plug-in as one line on stderr, like every
    problem the commands report (other warnings as ``default`` shows them)."""
    from collector.io.registry import PluginWarning

    def show(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, PluginWarning):
            print(f"collector: warning: {message}", file=sys.stderr)
        else:
            default(message, category, *args, **kwargs)

    return show


def _interrupt_as_keyboard_interrupt() -> None:
    """SIGINT from here on is Python's ``KeyboardInterrupt`` (which the commands catch to clean
    up), outside the import machinery (:func:`~collector.app.build.stop.outside_imports`), and
    sent again where it landed in a finalizer (:func:`~collector.app.build.stop.interrupts_kept`),
    instead of the entry point's early handler; a SIGINT that is ignored stays ignored."""
    import signal

    from collector.app.build.stop import interrupts_kept, outside_imports

    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, outside_imports(signal.default_int_handler))
        sys.unraisablehook = interrupts_kept(sys.unraisablehook)


def _exit_status(code: object) -> int:
    """The exit status ``sys.exit(code)`` gives (None is 0; other objects are printed, 1)."""
    if code is None:
        return EXIT_OK
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return EXIT_CHECK_FAILED


def _leave(code: int) -> None:
    """Exit with ``code`` once the exit handlers have run and stdout and stderr are flushed,
    without the interpreter's teardown.

    Every output is written and closed by then. The teardown would only cost time (garbage
    collections over every object still alive, about 0.2 s once a build's modules are loaded),
    and it can abort the process: Arrow's native thread pool, destroyed at exit while one of its
    threads is still running, calls ``std::terminate`` ("terminate called without an active
    exception", exit -6 instead of the command's own code).
    """
    import atexit

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that left (``| head``), or a closed stream
            pass
    os._exit(code)


if __name__ == "__main__":
    main()
