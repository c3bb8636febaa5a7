"""Issue 29: ``comanip analyze``'s memory bounded by the rows in evaluation, not by the bag.

The writers take the rows as the replay finishes them (bag/rows.py ``RowStream``); these tests check
that the outputs are those of the whole table written at once (the CSV's bytes, the Parquet table,
the summary, the figure's pixels, the fleet's worst moments), with the rows handed on in many small
chunks and out of order, and that what an analysis holds grows by the summary's few columns per
sample, not by the rows (tracemalloc: bytes, never a time)."""

import os
import random
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from comanip_ros.bag import rows as rows_module
from comanip_ros.bag.analysis import AnalysisOptions, analyze, analyze_bag
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
from comanip_ros.pipeline import PipelineConfig

CONFIG = PipelineConfig.from_parameters(dict(TALOS_PARAMETERS, area_warn=4000.0, area_error=3000.0))


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    return write_demo_bag(tmp_path_factory.mktemp("stream") / "bag", duration=4.0, rate=100.0)


CASES = {  # feasible set, table format, worker processes, friction every
    "none-csv-2-jobs": ("none", "csv", 2, 1),
    "torque-parquet": ("torque", "parquet", 1, 1),
    "friction-csv": ("friction", "csv", 1, 3),
}


@pytest.mark.parametrize("case", list(CASES))
def test_streamed_outputs_are_the_whole_tables(demo_bag, tmp_path, monkeypatch, case):
    """Rows handed on 64 at a time (the bag has 400, evaluated in blocks of up to 256, in two processes
    in one case): the table, summary, figure and worst moments are those the writers make from the
    whole table at once (the path of every earlier release)."""
    pytest.importorskip("pyarrow")
    pytest.importorskip("matplotlib")
    from comanip_ros.bag.csv_table import write_csv
    from comanip_ros.bag.figure import plot_analysis
    from comanip_ros.bag.fleet_records import summary_row, worst_moments
    from comanip_ros.bag.summary import AnalysisSummary, summarise
    from comanip_ros.bag.tables import read_table, sample_table

    feasible_set, table_format, jobs, every = CASES[case]
    monkeypatch.setattr(rows_module, "CHUNK", 64)
    config = replace(CONFIG, feasible_set=feasible_set)
    options = AnalysisOptions(figure=True, table_format=table_format, jobs=jobs, feasible_every=every)
    streamed = analyze(demo_bag, config, tmp_path / "streamed", options)
    kept = analyze(demo_bag, config, tmp_path / "kept", options, keep_rows=True)
    whole = kept.rows
    assert len(whole.status) == streamed.samples_read == 401 and streamed.evaluated > 300
    if feasible_set == "friction":
        assert streamed.friction_sets > 50 and whole.most_violated is not None
    # the table
    if table_format == "csv":
        write_csv(tmp_path / "whole.csv", whole, partial=streamed.partial_note())
        assert streamed.csv.read_bytes() == (tmp_path / "whole.csv").read_bytes()
        assert not list((tmp_path / "streamed").glob(".*.part"))
    else:
        table = read_table(streamed.parquet)
        assert table.num_rows == 401
        assert table.equals(sample_table(whole, bag=str(demo_bag), summary=streamed), check_metadata=True)
    # the summary
    again = AnalysisSummary(streamed.bag, thresholds=streamed.thresholds, samples_read=streamed.samples_read)
    summarise(again, whole)
    for name in ("skipped", "evaluated", "area", "feasible", "friction_sets", "friction_empty", "time_below"):
        assert getattr(streamed, name) == getattr(again, name), name
    assert streamed.area and streamed.time_below
    # the figure, pixel for pixel
    plot_analysis(tmp_path / "whole.png", whole, config, title=demo_bag.name)
    assert streamed.figure.read_bytes() == (tmp_path / "whole.png").read_bytes()
    # the fleet's row and worst moments
    assert summary_row("b", streamed) == summary_row("b", kept)
    moments = worst_moments("b", streamed, 20, separation=0.2)
    assert moments == worst_moments("b", kept, 20, separation=0.2) and moments


def test_row_stream_hands_on_rows_in_order_whatever_order_they_finish(monkeypatch):
    """Rows evaluated out of order (blocks in a shuffled order, failures, skipped rows between them):
    the blocks handed on are the rows in order with their own numbers, and the stream holds at most a
    chunk beside the rows still open."""
    from comanip_ros.bag.rows import RowStream, SampleRows

    monkeypatch.setattr(rows_module, "CHUNK", 50)
    rng = random.Random(3)
    kept = SampleRows()
    stream = RowStream(sinks=[kept])
    width = stream.width
    truth, pending, held = {}, [], []
    for i in range(1000):
        if rng.random() < 0.1:
            stream.skipped(i * 0.001, i, "contact_unknown")
            truth[i] = ("contact_unknown", None)
        else:
            assert stream.prepared(i * 0.001, i, (), "level") == i
            pending.append(i)
        if len(pending) == 7:  # a block, finished later and out of order
            held.append(pending)
            pending = []
        if len(held) == 5:  # five blocks finish, in a shuffled order
            rng.shuffle(held)
            for block in held:
                numbers = np.arange(len(block) * width, dtype=float).reshape(len(block), width) + 1000.0 * block[0]
                failures = {1: "evaluation_failed"} if rng.random() < 0.3 else {}
                stream.evaluated(block, numbers, failures)
                for k, i in enumerate(block):
                    truth[i] = (failures.get(k, "ok"), numbers[k])
            held = []
        assert len(stream.status) <= 3 * 50  # a chunk, and the rows from the oldest open one (at most 42 open)
    for block in held + [pending]:
        numbers = np.ones((len(block), width))
        stream.evaluated(block, numbers, {})
        truth.update({i: ("ok", numbers[k]) for k, i in enumerate(block)})
    stream.close()
    kept.close()
    assert stream.count == len(kept.status) == 1000 and not stream.status
    assert list(kept.stamp) == list(range(1000))
    for i, (status, numbers) in truth.items():
        assert kept.status[i] == status
        if numbers is None:
            assert np.isnan(kept.numbers[i]).all()
        else:
            assert np.array_equal(kept.numbers[i], numbers)
    assert stream.status_counts["contact_unknown"] == sum(1 for s, _ in truth.values() if s == "contact_unknown")


def _held_by_analysis(bag, out):
    """(bytes its summary still holds after the analysis, samples)."""
    import gc

    gc.collect()
    tracemalloc.start()
    try:
        summary = analyze_bag(bag, CONFIG, out, figure=False)
        gc.collect()
        with_rows = tracemalloc.get_traced_memory()[0]
        summary.rows = None
        gc.collect()
        held = with_rows - tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    return held, summary.samples_read


def test_what_an_analysis_keeps_grows_by_a_few_columns_per_sample_not_by_the_rows(tmp_path, monkeypatch):
    """A bag of 2 and one of 20 chunks of rows (chunks of 512 here): what the analysis keeps (its
    summary's rows) grows by less than 40 bytes a sample (the summary's columns: the evaluated samples'
    times, areas, stamps and contacts, 28 bytes); keeping the rows for the writers cost 175 (the numbers
    alone 96)."""
    monkeypatch.setattr(rows_module, "CHUNK", 512)
    short = write_demo_bag(tmp_path / "short", duration=1.0, rate=1000.0)
    long = write_demo_bag(tmp_path / "long", duration=10.0, rate=1000.0)
    held_short, n_short = _held_by_analysis(short, tmp_path / "a")
    held_long, n_long = _held_by_analysis(long, tmp_path / "b")
    samples = n_long - n_short
    assert samples > 8000 and held_short > 0
    held = (held_long - held_short) / samples
    assert held < 40, f"{held:.0f} bytes a sample"


def _envelope_at_once(t, y, buckets):
    """The envelope searched in one piece (every release before issue 29's memory work)."""
    n = len(t)
    if n <= 2 * buckets:
        return t, y
    size = -(-n // buckets)
    runs = np.concatenate([y, np.full(size * buckets - n, np.nan)]).reshape(buckets, size)
    low = np.where(np.isnan(runs), np.inf, runs).argmin(axis=1)
    high = np.where(np.isnan(runs), -np.inf, runs).argmax(axis=1)
    start = np.arange(buckets) * size
    keep = np.unique(np.concatenate([start + low, start + high]))
    keep = keep[keep < n]
    return t[keep], y[keep]


@pytest.mark.parametrize("n", [0, 7, 8000, 8001, 12345, 40000, 99991])
def test_envelope_in_pieces_keeps_the_samples_of_the_envelope_at_once(n, monkeypatch):
    """The figure's envelope searched a few hundred samples at a time keeps exactly the samples the
    search of the whole line keeps (NaN runs, a last run cut short, ties)."""
    from comanip_ros.bag import figure

    monkeypatch.setattr(figure, "ENVELOPE_SAMPLES", 300)
    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-3
    y = np.round(rng.normal(size=n), 1)  # ties inside a run
    y[rng.random(n) < 0.05] = np.nan
    y[n // 3:n // 3 + 500] = np.nan  # whole runs without a number
    for buckets in (4000, 7, 1):
        got, want = figure.envelope(t, y, buckets), _envelope_at_once(t, y, buckets)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1], equal_nan=True)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux) to fill a disk")
def test_a_table_that_cannot_be_written_fails_the_analysis_and_leaves_the_earlier_table(demo_bag, tmp_path):
    """The table's writes fail half way (its file is /dev/full: no space left): the analysis fails with
    the table's OutputError, nothing of the failed table is left, and an earlier run's table is as it was."""
    from comanip_ros.exceptions import OutputError

    out = tmp_path / "out"
    out.mkdir()
    (out / "comanip.csv").write_text("an earlier run's table\n")
    (out / ".comanip.csv.part").symlink_to("/dev/full")
    with pytest.raises(OutputError, match="comanip.csv.*(space|No space)"):
        analyze_bag(demo_bag, CONFIG, out, figure=False)
    assert (out / "comanip.csv").read_text() == "an earlier run's table\n"
    assert sorted(p.name for p in out.iterdir()) == ["comanip.csv"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux) to fill a disk")
def test_a_partial_table_that_cannot_be_finished_leaves_the_earlier_table(tmp_path):
    """A bag read in part: its table is written whole again at the end, its partial line first; when that
    write fails (no space left), the earlier run's table is as it was and nothing else is left."""
    from comanip_ros.bag.csv_table import CsvTable
    from comanip_ros.core.feasible_set import FeasibleSet

    path = tmp_path / "comanip.csv"
    path.write_text("an earlier run's table\n")
    table = CsvTable(path, FeasibleSet.NONE)
    (tmp_path / ".comanip.csv.whole").symlink_to("/dev/full")
    with pytest.raises(OSError):
        table.finish(partial="read in part")
    table.discard()
    assert path.read_text() == "an earlier run's table\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["comanip.csv"]
