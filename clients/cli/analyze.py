"""``axiscal analyze PATH [--json] [--out DIR]``: ISO 230-2 / VDI 3441 figures of a test.

Imports stay inside the command so ``axiscal --help`` and a 10 × 5 table stay fast
(polars is imported only for big or Parquet files and for legacy exports).
"""

from __future__ import annotations

import sys
from pathlib import Path

import click


class BadInput(click.ClickException):
    """One line on stderr, exit status 2 (the CLI's rule for a user's mistake)."""

    exit_code = 2


@click.command()
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (metrics in µm, positions, ...) to stdout.")
@click.option("--out", "out", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Write results.json, data.json and the compensation files into DIR.")
@click.option("--legacy/--points", "legacy", default=None,
              help="Read PATH as a legacy time-series export / as a points table (default: detect).")
@click.option("--reference-temp", type=float, default=20.0, show_default=True,
              help="Reference temperature (°C) for the environment offset and the material correction.")
@click.option("--expansion", "expansion", type=float, default=None, metavar="PPM_PER_K",
              help="Correct to the reference temperature with this expansion coefficient (needs material_temp_c).")
@click.option("--datum", type=float, default=0.0, show_default=True, help="Where the interferometer was zeroed (mm).")
@click.option("--pitch-baseline", type=float, default=None, metavar="MM", help="Baseline ch1–ch2 for pitch (mm).")
@click.option("--yaw-baseline", type=float, default=None, metavar="MM", help="Baseline ch3–ch2 for yaw (mm).")
@click.option("--beam-sign", "beam_sign", type=click.IntRange(-1, 1), default=1, show_default=True,
              help="-1 when the table's readings (actual_mm, ch1..ch3) fall as the axis moves up: the displacement "
                   "about --datum and the channels are mirrored (a legacy export says it in its header).")
@click.option("--directional", is_flag=True, help="Also write separate up/down correction tables and a backlash value.")
@click.option("--zero-at", type=float, default=None, metavar="MM", help="Shift the corrections to zero at this target.")
@click.option("--acs-axis", type=int, default=0, show_default=True, help="Axis number in the ACS error-map program.")
@click.option("--comp-step", type=float, default=None, metavar="MM",
              help="Point interval of the controller files (ACS, Siemens, FANUC 3624) "
                   "[default: smallest target spacing, ending on the last target].")
@click.option("--reference-point", type=float, default=None, metavar="MM",
              help="Machine position of the reference point: Siemens EEC value 0 there, FANUC 3620 "
                   "[default: --zero-at, else the first target].")
@click.option("--fanuc-reference-number", type=click.IntRange(0), default=None, metavar="N",
              help="FANUC 3620: compensation number of the reference position [default: smallest keeping all >= 0].")
@click.option("--fanuc-increment-system", type=click.Choice(["IS-B", "IS-C"]), default="IS-B", show_default=True,
              help="FANUC increment system: unit of the values and of 3624 (IS-B 0.001 mm, IS-C 0.0001 mm).")
@click.option("--fanuc-axis", type=click.IntRange(1), default=1, show_default=True, help="FANUC axis number (A of the tape).")
@click.option("--siemens-axis", default="AX1", show_default=True, help="SINUMERIK machine axis name in $AA_ENC_COMP.")
@click.option("--siemens-max-points", type=click.IntRange(2), default=None, metavar="N",
              help="Largest Siemens EEC table: the axis's MD38000 $MA_MM_ENC_COMP_MAX_POINTS [default: an 808D's].")
@click.option("--acs-max-points", type=click.IntRange(2), default=None, metavar="N",
              help="Largest ACS error map [default: the ACS driver's limit].")
@click.option("--separator", default=None, metavar="SEP",
              help="CSV field separator ';', ',' or tab (default: detected from the content).")
@click.option("--decimal", default=None, metavar="MARK",
              help="Decimal mark '.' or ',' (default: detected from the content).")
@click.option("--max-deviation", "max_deviation", default=None, metavar="BOUND",
              help="Refuse |actual − target| above BOUND, with its unit: e.g. 2mm or 500um (default 1mm).")
def analyze(path: Path, as_json: bool, out: Path | None, legacy: bool | None, reference_temp: float,
            expansion: float | None, datum: float, pitch_baseline: float | None, yaw_baseline: float | None,
            beam_sign: int, directional: bool, zero_at: float | None, acs_axis: int, comp_step: float | None,
            reference_point: float | None, fanuc_reference_number: int | None, fanuc_increment_system: str,
            fanuc_axis: int, siemens_axis: str, siemens_max_points: int | None, acs_max_points: int | None,
            separator: str | None, decimal: str | None, max_deviation: str | None) -> None:
    """Evaluate the points table (CSV or Parquet) or legacy time-series export at PATH.

    A points table has one row per captured approach: target_mm, run, direction
    (up/down, +/-, forward/backward) and actual_mm or deviation_um.
    """
    from axiscal.evaluation.analysis import AnalysisOptions, analyze as run_analysis, load_input
    from axiscal.evaluation.errors import InputError

    read_options = _read_options(separator, decimal, max_deviation, beam_sign, datum)
    for name, value in (("--pitch-baseline", pitch_baseline), ("--yaw-baseline", yaw_baseline)):
        if value is not None and not value > 0:
            raise BadInput(f"{name} must be positive, got {value}")
    if comp_step is not None and not comp_step > 0:
        raise BadInput(f"--comp-step must be positive, got {comp_step}")
    if beam_sign == 0:
        raise BadInput("--beam-sign must be 1 or -1, got 0")
    opts = AnalysisOptions(reference_c=reference_temp, expansion_ppm_per_k=expansion, datum_mm=datum,
                           pitch_baseline_mm=pitch_baseline, yaw_baseline_mm=yaw_baseline, beam_sign=beam_sign,
                           directional_compensation=directional, zero_at_mm=zero_at)
    try:
        points, imported = load_input(path, legacy=legacy, read_options=read_options)
        result = run_analysis(points, opts, legacy=imported)
    except InputError as exc:
        raise BadInput(str(exc)) from None
    except OSError as exc:
        raise BadInput(f"{path}: cannot read ({exc.strerror or exc})") from None

    if out is not None:
        from axiscal.controllers.files import ControllerOptions  # only the files need it (issue 16: a lean --json)
        from axiscal.evaluation.outputs import write_outputs

        limits = {k: v for k, v in (("acs_max_points", acs_max_points), ("siemens_max_points", siemens_max_points))
                  if v is not None}
        machines = ControllerOptions(step_mm=comp_step, reference_mm=reference_point, acs_axis=acs_axis,
                                     siemens_axis=siemens_axis, fanuc_axis=fanuc_axis,
                                     fanuc_reference_number=fanuc_reference_number,
                                     fanuc_increment_system=fanuc_increment_system, **limits)
        try:
            written = write_outputs(result, out, controller=machines)
        except InputError as exc:
            raise BadInput(str(exc)) from None
        except OSError as exc:
            raise BadInput(f"{out}: cannot write ({exc.strerror or exc})") from None
        if not as_json:
            for p in written:
                click.echo(f"wrote {p}", err=True)

    if as_json:
        from axiscal.evaluation.outputs import encode_json, summary_document

        sys.stdout.buffer.write(encode_json(summary_document(result)) + b"\n")
        sys.stdout.flush()
        return
    from axiscal.evaluation.report_text import render_text

    click.echo(render_text(result))


def tune_process() -> None:
    """Settings of the short-lived ``axiscal analyze`` process, made by the console entry
    (``clients/cli/__init__.py`` ``main``), never in a process that runs the command in-process
    (issue 16, each measured on the 2-core machine under load; what the user set in the
    environment wins):

    * OpenBLAS starts no thread pool (``OPENBLAS_NUM_THREADS=1``, read when numpy loads it:
      OpenBLAS USAGE.md, "export OPENBLAS_NUM_THREADS=1"; OMP_NUM_THREADS, if set, is left to decide):
      ``analyze`` makes no BLAS call, and starting the pool was a third of numpy's import
      (0.097 → 0.069 s CPU, median of 15 fresh processes);
    * numpy asks for no transparent huge pages for its big arrays (``NUMPY_MADVISE_HUGEPAGE=0``,
      read at numpy's import: https://numpy.org/devdocs/reference/global_state.html): a few
      8 MB arrays gain nothing, and the kernel compacting memory to find huge pages cost up
      to 1 s of system time;
    * pyarrow allocates from the C heap, not mimalloc (``ARROW_DEFAULT_MEMORY_POOL=system``,
      read at pyarrow's import: https://arrow.apache.org/docs/r/reference/MemoryPool.html):
      mimalloc's first arena cost a Parquet read 0.1–0.7 s of system time in 4 of 6 runs,
      the C heap 0.04–0.08 s in all;
    * glibc keeps freed big blocks for the next array instead of unmapping them
      (``mallopt`` M_MMAP_THRESHOLD / M_TRIM_THRESHOLD, mallopt(3)): every million-row
      temporary was a fresh mapping to fault in and unmap again; and one arena for every
      thread (M_ARENA_MAX 1): what pyarrow's reader threads free, numpy's arrays on the main
      thread reuse (a big CSV: 44 900 → 39 500 page faults, CPU −0.012 s);
    * at exit the collector skips the objects alive then (``gc.freeze``, Python's gc docs):
      the interpreter's last full collection walked every object of numpy, polars and
      pyarrow only to free memory the process is about to return anyway;
    * the cyclic collector is off (``gc.disable``): its ~60 young collections during the
      imports cost 9–10 ms CPU (``gc.callbacks``, 1 M rows) and freed nothing — the
      evaluation's data are numpy arrays, reference-counted; what cycles a run leaves are
      returned with the process.
    """
    import atexit
    import gc
    import os

    if "numpy" not in sys.modules:
        os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
        if not any(k in os.environ for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")):
            os.environ["OPENBLAS_NUM_THREADS"] = "1"
    if "pyarrow" not in sys.modules:
        os.environ.setdefault("ARROW_DEFAULT_MEMORY_POOL", "system")
    if not any(k in os.environ for k in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_ARENA_MAX")):
        try:
            import ctypes

            libc = ctypes.CDLL("libc.so.6")
        except OSError:  # not glibc (musl, macOS, Windows): its own defaults
            pass
        else:
            libc.mallopt(_M_TRIM_THRESHOLD, 1 << 30)
            libc.mallopt(_M_MMAP_THRESHOLD, 1 << 28)
            libc.mallopt(_M_ARENA_MAX, 1)
    atexit.register(gc.freeze)
    gc.disable()


#: glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -3, -8


def _read_options(separator: str | None, decimal: str | None, max_deviation: str | None, beam_sign: int,
                  datum: float):  # -> ReadOptions
    from axiscal.evaluation.csvdialect import decimal_option, separator_option
    from axiscal.evaluation.points import MAX_DEVIATION_UM, ReadOptions

    try:
        sep, dec = separator_option(separator), decimal_option(decimal)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    bound = MAX_DEVIATION_UM if max_deviation is None else _deviation_um(max_deviation)
    # the plausibility checks see the readings signed as the analysis signs them (--beam-sign 0 is refused later)
    return ReadOptions(separator=sep, decimal=dec, max_deviation_um=bound, beam_sign=beam_sign or 1, datum_mm=datum)


def _deviation_um(text: str) -> float:
    """``2mm``, ``0.5 mm``, ``500um``, ``500µm`` → µm; the unit is required (a bare number is ambiguous)."""
    t = text.strip().lower().replace("µ", "u").replace("μ", "u").replace(" ", "")
    for suffix, factor in (("mm", 1000.0), ("um", 1.0)):
        if t.endswith(suffix):
            try:
                value = float(t[: -len(suffix)]) * factor
            except ValueError:
                break
            if value > 0:
                return value
            break
    raise BadInput(f"--max-deviation {text!r}: give a positive bound with its unit, e.g. 2mm or 500um")
