"""The analysis figure: horizontal area and radii over time, contact phases shaded, thresholds drawn;
with the torque-limit set or the friction set (``feasible_set``) a third panel: its guaranteed
horizontal accelerations (projection and level cut) and their thresholds, empty friction sets marked."""

from __future__ import annotations

from pathlib import Path
from typing import Union

import numpy as np

from ..core.feasible_set import FeasibleSet
from ..core.metrics import metric
from .columns import column as column_of
from .columns import number_index
from .rows import Column, RowBlock, SampleRows
from .summary import SummaryColumns

#: A line of the figure keeps at most twice this many samples: each bucket's lowest and highest.
ENVELOPE_BUCKETS = 4000
#: Samples of a line the envelope searches at a time.
ENVELOPE_SAMPLES = 65536


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = ENVELOPE_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` thinned to at most ``2 buckets`` samples, in time order: the lowest and the highest sample of
    each of ``buckets`` runs of equal length (an all-NaN run keeps a NaN: the line's gap). At a figure's width
    the line looks the same, and no dip or peak is lost; a long bag's figure is drawn from a few thousand
    points instead of every sample (600,000 for ten minutes at 1 kHz). The runs are searched
    :data:`ENVELOPE_SAMPLES` samples at a time: the search's copies stay that small, whatever the bag."""
    n = len(t)
    if n <= 2 * buckets:
        return t, y
    size = -(-n // buckets)
    step = max(1, ENVELOPE_SAMPLES // size)  # runs searched at a time
    kept = []
    for first in range(0, buckets, step):
        count = min(step, buckets - first)
        lo, hi = first * size, min((first + count) * size, n)
        if lo >= n:  # (runs wholly past the end: each would keep only samples past it)
            break
        runs = np.concatenate([y[lo:hi], np.full(count * size - (hi - lo), np.nan)]).reshape(count, size)
        nan = np.isnan(runs)
        low = np.where(nan, np.inf, runs).argmin(axis=1)
        high = np.where(nan, -np.inf, runs).argmax(axis=1)
        start = lo + np.arange(count) * size
        kept += [start + low, start + high]
    keep = np.unique(np.concatenate(kept))
    keep = keep[keep < n]
    return t[keep], y[keep]


def _thresholds(ax, warn: float, error: float) -> None:
    """The WARN and ERROR levels (0: not set) as dashed lines."""
    for value, name, color in ((warn, "WARN", "orange"), (error, "ERROR", "red")):
        if value:
            ax.axhline(value, color=color, ls="--", lw=1.2, label=f"{name} threshold ({value:g})")


class FigureData:
    """A sink of the rows (rows.py :class:`~comanip_ros.bag.rows.RowStream`): what the analysis figure
    draws, kept as the rows come: the contact phases (a run of equal contact sets is its start), the
    radii and the torque-limit set's lines of every evaluated sample, and the friction set's points
    (its samples only); the times and the areas are the summary's ``columns``
    (:class:`~comanip_ros.bag.summary.SummaryColumns`). The lines are thinned (:func:`envelope`) when
    drawn: each bucket's size needs the count of the samples, known at the end."""

    TORQUE = ("torque_horizontal_area", "torque_guaranteed_acceleration", "torque_level_cut_guaranteed_acceleration")
    FRICTION = ("friction_horizontal_area", "friction_guaranteed_acceleration",
                "friction_level_cut_guaranteed_acceleration", "friction_empty")

    def __init__(self, columns: SummaryColumns):
        self.columns = columns
        self.feasible_set = feasible_set = columns.feasible_set
        self.feasible = feasible_set is FeasibleSet.TORQUE
        self.friction = feasible_set is FeasibleSet.FRICTION
        self.index = number_index(feasible_set)  # the record's positions in the numbers
        self.radii = {radius: Column() for radius in metric("radii").columns}
        self.lines = {name: Column() for name in (self.TORQUE if self.feasible else ())}
        self.points = {name: Column() for name in (("t",) + self.FRICTION if self.friction else ())}
        self.phases: list = []  # (start s, contacts label) of each run of equal contact sets

    def take(self, block: RowBlock) -> None:
        """The figure's share of ``block`` (the next rows)."""
        ok = block.ok()
        if not ok.any():
            return
        numbers, index = block.numbers[ok], self.index
        t = block.t[ok]
        labels = [label for label, good in zip(block.labels(), ok.tolist()) if good]
        phases = self.phases
        for k, label in enumerate(labels):
            if not phases or phases[-1][1] != label:
                phases.append((float(t[k]), label))
        for radius, values in self.radii.items():
            values.extend(numbers[:, index[radius]])
        for name, values in self.lines.items():
            values.extend(numbers[:, index[column_of(name)]])
        if self.friction:
            got = np.isfinite(numbers[:, index[column_of("friction_horizontal_area")]])
            self.points["t"].extend(t[got])
            for name in self.FRICTION:
                self.points[name].extend(numbers[got, index[column_of(name)]])

    @property
    def nbytes(self) -> int:
        """The bytes of the columns kept (the summary's aside)."""
        return sum(c.nbytes for c in (*self.radii.values(), *self.lines.values(), *self.points.values()))

    def phase_spans(self) -> list:
        """(start, end, contact set) of each run of equal contact sets (s)."""
        phases = self.phases
        if not phases:
            return []
        last = float(self.columns.t.array()[-1])
        return [(start, phases[k + 1][0] if k + 1 < len(phases) else last, label)
                for k, (start, label) in enumerate(phases)]


def plot_analysis(path: Path, rows: Union[FigureData, SampleRows], config, title: str = "") -> Path:
    """The analysis figure of ``rows`` (the figure's data, or a whole table, closed) at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not isinstance(rows, FigureData):
        columns = SummaryColumns(rows.feasible_set)
        data = FigureData(columns)
        block = rows.block()
        columns.take(block)
        data.take(block)
        rows = data
    feasible = rows.feasible
    friction = rows.friction
    third = feasible or friction
    fig, axes = plt.subplots(3 if third else 2, 1, sharex=True, figsize=(10, 9.0 if third else 6.5),
                             constrained_layout=True)
    ax_area, ax_radii = axes[0], axes[1]
    if rows.columns.t.size:
        t = rows.columns.t.array()
        lines = {name: values.array() for name, values in rows.lines.items()}
        lines["horizontal_area"] = rows.columns.area.array()
        points = {name: values.array() for name, values in rows.points.items()}

        def of(name: str) -> np.ndarray:  # the record's metric ``name``, evaluated samples
            return lines[name]

        palette = plt.get_cmap("Pastel1").colors
        spans = rows.phase_spans()
        sets = list(dict.fromkeys(label for _, _, label in spans))
        for start, end, cset in spans:
            color = palette[sets.index(cset) % len(palette)]
            for ax in axes:
                ax.axvspan(start, end, color=color, alpha=0.6, lw=0)
        handles = [plt.Rectangle((0, 0), 1, 1, color=palette[k % len(palette)], alpha=0.6) for k in range(len(sets))]
        labels = [("contacts: " + s.replace("|", ", ")) if s else "no contact" for s in sets]
        ax_area.plot(*envelope(t, of("horizontal_area")), color="black", lw=1.4, label="horizontal area (ellipse)")
        if feasible:
            ax_area.plot(*envelope(t, of("torque_horizontal_area")), color="tab:orange", lw=1.2,
                         label="horizontal area (torque-limit set)")
            ax_g = axes[2]
            ax_g.plot(*envelope(t, of("torque_guaranteed_acceleration")), color="tab:orange", lw=1.3,
                      label="projection")
            cut = of("torque_level_cut_guaranteed_acceleration")
            ax_g.plot(*envelope(t, np.where(np.isfinite(cut), cut, np.nan)), color="tab:purple", lw=1.1,
                      label="level cut (CoM height held)")
            _thresholds(ax_g, config.guaranteed_acceleration_warn, config.guaranteed_acceleration_error)
            ax_g.axhline(0.0, color="grey", lw=0.8)
            ax_g.legend(loc="upper right", fontsize=8)
        if friction:
            t_got = points["t"]  # the samples with a friction set
            ax_area.plot(t_got, points["friction_horizontal_area"], color="tab:green", lw=1.2, marker=".", ms=3,
                         label="horizontal area (friction set)")
            ax_g = axes[2]
            ax_g.plot(t_got, points["friction_guaranteed_acceleration"], color="tab:green", lw=1.3,
                      marker=".", ms=3, label="friction set: projection")
            cut = points["friction_level_cut_guaranteed_acceleration"]
            ax_g.plot(t_got, np.where(np.isfinite(cut), cut, np.nan), color="tab:olive", lw=1.1,
                      label="friction set: level cut (CoM height held)")
            empty = points["friction_empty"] > 0.5
            if empty.any():
                ax_g.plot(t_got[empty], np.zeros(empty.sum()), "rx", ms=6, label="empty: a contact cannot be kept")
            _thresholds(ax_g, config.guaranteed_acceleration_warn, config.guaranteed_acceleration_error)
            ax_g.axhline(0.0, color="grey", lw=0.8)
            ax_g.legend(loc="upper right", fontsize=8)
        _thresholds(ax_area, config.area_warn, config.area_error)
        for k, (radius, color) in enumerate(zip(metric("radii").columns, ("tab:red", "tab:green", "tab:blue"))):
            ax_radii.plot(*envelope(t, rows.radii[radius].array()), color=color, lw=1.2, label=f"radius {k + 1}")
        area_legend = ax_area.legend(loc="upper right", fontsize=8)
        ax_area.add_artist(area_legend)
        ax_radii.legend(handles, labels, loc="upper left", fontsize=8, title="contact phases", title_fontsize=8)
        ax_radii.add_artist(ax_radii.legend(loc="upper right", fontsize=8))
        ax_radii.legend(handles, labels, loc="upper left", fontsize=8, title="contact phases", title_fontsize=8)
    else:
        ax_area.text(0.5, 0.5, "no sample could be evaluated", ha="center", va="center", transform=ax_area.transAxes)
    ax_area.set_ylabel("horizontal area ((m/s²)²)")
    ax_radii.set_ylabel("radii (m/s²)")
    axes[-1].set_xlabel("time (s)")
    ax_area.set_title(f"CoM dynamic manipulability{': ' + title if title else ''}")
    for ax in (ax_area, ax_radii):
        ax.set_ylim(bottom=0)
    for ax in axes:
        ax.grid(alpha=0.3)
    if third:
        axes[2].set_ylabel("guaranteed horizontal\nacceleration (m/s²)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: The fleet figure shows at most this many bags (the lowest minimum areas); the table has them all.
FLEET_FIGURE_BAGS = 40


def plot_fleet(path: Path, rows: list) -> Path:
    """The fleet's bags ranked by their lowest horizontal area (the worst at the top): each bag's
    min / median / max with its own WARN and ERROR thresholds, and the time it spent below them
    (share of its duration); failed bags listed with their reason."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = ("ok", "partial")  # partial: analysed from what could be read of the bag, so labelled
    analysed = sorted((r for r in rows if r.get("status") in done and r.get("area_min") is not None),
                      key=lambda r: (r["area_min"], r["bag"]))
    unevaluated = [r for r in rows if r.get("status") in done and r.get("area_min") is None]
    failed = [r for r in rows if r.get("status") not in done]
    shown = analysed[:FLEET_FIGURE_BAGS]
    notes = [f"{r['bag']}: no sample evaluated" for r in unevaluated] + \
        [f"{r['bag']}: FAILED: {r.get('reason') or ''}" for r in failed]
    if len(analysed) > len(shown):
        notes.insert(0, f"{len(analysed) - len(shown)} more bags (higher minima) in the fleet table")
    notes = [n if len(n) <= 150 else n[:147] + "..." for n in notes]
    height = 1.8 + 0.32 * max(len(shown), 1) + 0.2 * min(len(notes), 12)
    fig, (ax, ax_time) = plt.subplots(1, 2, sharey=True, figsize=(12, height), gridspec_kw={"width_ratios": [3, 1]},
                                      constrained_layout=True)
    y = np.arange(len(shown))
    for k, r in enumerate(shown):
        ax.plot([r["area_min"], r["area_max"]], [k, k], color="grey", lw=2, solid_capstyle="butt")
        for key, color in (("area_warn", "orange"), ("area_error", "red")):
            if r.get(key):
                ax.plot([r[key]] * 2, [k - 0.35, k + 0.35], color=color, lw=1.5)
    if shown:
        ax.plot([r["area_min"] for r in shown], y, "v", color="tab:red", label="min")
        ax.plot([r["area_median"] for r in shown], y, "o", color="black", ms=4, label="median")
        ax.plot([r["area_max"] for r in shown], y, "|", color="grey", ms=10, label="max")
        ax.plot([], [], color="orange", lw=1.5, label="WARN threshold")
        ax.plot([], [], color="red", lw=1.5, label="ERROR threshold")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.08 - 0.6 / height), ncol=5, fontsize=8, frameon=False)
        for key, color, offset in (("time_below_area_warn_s", "orange", -0.18), ("time_below_area_error_s", "red",
                                                                                   0.18)):
            share = [100.0 * (r.get(key) or 0.0) / r["duration_s"] if r.get("duration_s") else 0.0 for r in shown]
            ax_time.barh(y + offset, share, height=0.34, color=color, label="below " + key[len("time_below_"):-2])
        ax_time.legend(loc="upper left", bbox_to_anchor=(0.0, -0.08 - 0.6 / height), ncol=2, fontsize=8,
                       frameon=False)
    else:
        ax.text(0.5, 0.5, "no bag with an evaluated sample", ha="center", va="center", transform=ax.transAxes)
    ax.set_yticks(y)
    ax.set_yticklabels([f"{r['bag']} ({r.get('robot') or '?'})" + (" PARTIAL" if r.get("status") == "partial" else "")
                        for r in shown], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("horizontal area ((m/s²)²)")
    ax.set_xlim(left=0)
    ax.set_title(f"fleet: {len(rows)} bags ranked by their lowest horizontal area")
    ax_time.set_xlabel("time below threshold (% of the bag)")
    ax_time.set_xlim(0, 100)
    for a in (ax, ax_time):
        a.grid(alpha=0.3, axis="x")
    if notes:
        shown_notes = notes[:12] + ([f"... {len(notes) - 12} more"] if len(notes) > 12 else [])
        fig.text(0.01, 0.0, "\n".join(shown_notes), fontsize=7, color="darkred", va="bottom", ha="left")
        fig.get_layout_engine().set(rect=(0, 0.2 * len(shown_notes) / height, 1, 1 - 0.2 * len(shown_notes) / height))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
