"""The study's figure (``study.png``), chosen by the kinds of its axes:

- **one numeric axis** (a joint group, a torque-limit or link mass scale), alone or with a categorical
  one (postures, contact sets, one line per value): the metrics against the swept parameter, six
  panels (the ellipsoid's horizontal area; the torque-limit and friction sets' horizontal areas; their
  guaranteed horizontal accelerations; the radii; ``s_in`` and ``s_out``; the CoM height). Cases with a
  contact off the ground are ringed in red (and shaded grey without a categorical axis); an empty friction
  set is a red cross on the zero line.
- **two numeric axes**: heat maps of the ellipsoid's horizontal area, the torque-limit set's area and
  guaranteed accelerations (and the friction set's); cases off the ground crossed out.
- **categorical axes only** (named postures, contact sets): side by side, one panel per case on the same
  scale, the horizontal ellipse, the torque-limit set's projection and level cut, the friction set's
  projection and the guaranteed acceleration's disc, with a sketch of the posture (side view; the
  plane of a planar chain). More than :data:`MAX_PANELS` cases: bar charts instead.

Drawing needs matplotlib (the ``bag`` extra); it is imported only here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..core import metrics as record
from ..core.feasible_set import FeasibleSet
from .evaluate import StudyResult

#: Side-by-side panels at most (categorical studies); beyond, bar charts.
MAX_PANELS = 36
#: Heat-map cells at most with their value written in.
MAX_ANNOTATED_CELLS = 100

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
            "tab:olive", "tab:cyan")
_STYLES = ("-", "--", ":", "-.")
_LABELS = {
    "horizontal_area": "ellipsoid", "torque_horizontal_area": "torque set, projection",
    "torque_level_cut_area": "torque set, level cut", "friction_horizontal_area": "friction set",
    "torque_guaranteed_acceleration": "torque set, projection",
    "torque_level_cut_guaranteed_acceleration": "torque set, level cut",
    "friction_guaranteed_acceleration": "friction set", "r1": "r1", "r2": "r2", "r3": "r3", "s_in": "s_in",
    "s_out": "s_out", "com_z": "CoM height",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_study(result: StudyResult, path: Path) -> Path:
    """Draw the study's figure into ``path`` (PNG) and return it."""
    axes = result.spec.axes
    numeric = [a for a in axes if a.numeric]
    if len(numeric) == 2:
        return _heat_maps(result, path)
    if numeric:
        return _curves(result, path)
    if len(result.cases) <= MAX_PANELS:
        return _side_by_side(result, path)
    return _bars(result, path)


def _finite(values: np.ndarray) -> np.ndarray:
    """``values`` as floats with ``inf`` and ``-inf`` as NaN (not drawn)."""
    out = np.asarray(values, dtype=float).copy()
    out[~np.isfinite(out)] = np.nan
    return out


def _unit(axis, spec) -> str:
    if axis.kind == "joints":
        return spec.angles
    return "scale"


def _title(result: StudyResult) -> str:
    spec = result.spec
    return f"{spec.name}: {result.robot.name}, weighting {spec.weighting.name}, {len(result.cases)} cases"


def _panels(result: StudyResult) -> list[tuple[str, str, list[str]]]:
    friction = result.spec.friction is not None
    return [
        ("ellipsoid: horizontal projection", "area (m/s²)²", ["horizontal_area"]),
        ("exact sets: horizontal area", "area (m/s²)²",
         ["torque_horizontal_area", "torque_level_cut_area"] + (["friction_horizontal_area"] if friction else [])),
        ("guaranteed horizontal acceleration", "m/s²",
         ["torque_guaranteed_acceleration", "torque_level_cut_guaranteed_acceleration"]
         + (["friction_guaranteed_acceleration"] if friction else [])),
        ("ellipsoid radii", "m/s²", ["r1", "r2", "r3"]),
        ("ellipsoid against the torque set", "scale", ["s_in", "s_out"]),
        ("CoM height", "m", ["com_z"]),
    ]


# ---------------------------------------------------------------------------------------------- curves
def _curves(result: StudyResult, path: Path) -> Path:
    plt = _pyplot()
    spec, table = result.spec, result.table
    x_axis = next(a for a in spec.axes if a.numeric)
    groups = [a for a in spec.axes if not a.numeric]
    if groups:  # one curve per value of the categorical axis
        group = groups[0]
        curves = [(str(v), table[group.name] == v) for v in group.values]
    else:
        curves = [("", np.ones(len(table), bool))]
    panels = _panels(result)
    fig, grid = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
    x_all = table[x_axis.name]
    off = np.array([bool(s) for s in table["off_ground"]])
    for ax, (title, ylabel, metrics) in zip(grid.flat, panels):
        for k, (name, rows) in enumerate(curves):
            x = x_all[rows]
            for m, metric in enumerate(metrics):
                colour = _COLOURS[(k if groups else m) % len(_COLOURS)]
                style = _STYLES[m % len(_STYLES)] if groups else "-"
                label = _LABELS.get(metric, metric) + (f" — {name}" if groups else "")
                y = _finite(table[metric][rows])
                ax.plot(x, y, style, color=colour, marker="o", ms=3, lw=1.4, label=label)
                lifted = off[rows]
                if lifted.any():  # ringed: evaluated with a contact the posture does not make
                    ax.plot(x[lifted], y[lifted], "o", mfc="none", mec="red", ms=8, mew=1.2)
        if "friction_guaranteed_acceleration" in metrics and "friction_empty" in (table.dtype.names or ()):
            empty = table["friction_empty"]
            if empty.any():
                ax.plot(x_all[empty], np.zeros(int(empty.sum())), "x", color="red", ms=8, mew=2,
                        label="friction set empty")
        if not groups:
            _shade_off_ground(ax, x_all, off)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(f"{x_axis.name} ({_unit(x_axis, spec)})")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if len(metrics) > 1 or groups:
            ax.legend(fontsize=7)
    fig.suptitle(_title(result) + ("; red rings (and grey): a contact off the ground" if off.any() else ""))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def _shade_off_ground(ax, x: np.ndarray, off: np.ndarray) -> None:
    """Grey bands over the parameter values where a case has a contact off the ground."""
    values = np.unique(x)
    if len(values) < 2 or not off.any():
        return
    half = np.diff(values) / 2.0  # each band reaches halfway to the neighbouring values, not beyond the ends
    lower = np.concatenate(([values[0]], values[1:] - half))
    upper = np.concatenate((values[:-1] + half, [values[-1]]))
    for value, lo, hi in zip(values, lower, upper):
        if off[x == value].any():
            ax.axvspan(lo, hi, color="0.85", zorder=0, lw=0)


# ---------------------------------------------------------------------------------------------- heat maps
def _heat_maps(result: StudyResult, path: Path) -> Path:
    plt = _pyplot()
    spec, table = result.spec, result.table
    first, second = spec.axes
    metrics = ["horizontal_area", "torque_horizontal_area", "torque_guaranteed_acceleration",
               "torque_level_cut_guaranteed_acceleration"]
    if spec.friction is not None:
        metrics += ["friction_horizontal_area", "friction_guaranteed_acceleration"]
    columns = 3 if len(metrics) > 4 else 2
    rows = math.ceil(len(metrics) / columns)
    fig, grid = plt.subplots(rows, columns, figsize=(5.2 * columns, 4.4 * rows), constrained_layout=True,
                             squeeze=False)
    shape = (len(first.values), len(second.values))  # the table is the product, the first axis outermost
    off = np.array([bool(s) for s in table["off_ground"]]).reshape(shape)
    empty = table["friction_empty"].reshape(shape) if spec.friction is not None else np.zeros(shape, bool)
    names = dict(_panels_names())
    for ax, metric in zip(grid.flat, metrics):
        values = _finite(table[metric]).reshape(shape)
        friction = record.metric(metric).feasible_set is FeasibleSet.FRICTION  # its empty cells say so
        cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")  # no value (an empty set): grey
        # rows: the second axis (y), columns: the first (x)
        image = ax.imshow(np.ma.masked_invalid(values.T), origin="lower", cmap=cmap, aspect="auto")
        fig.colorbar(image, ax=ax, shrink=0.9)
        ax.set_xticks(range(shape[0]), [f"{v:g}" for v in first.values], fontsize=7, rotation=45)
        ax.set_yticks(range(shape[1]), [f"{v:g}" for v in second.values], fontsize=7)
        ax.set_xlabel(f"{first.name} ({_unit(first, spec)})")
        ax.set_ylabel(f"{second.name} ({_unit(second, spec)})")
        ax.set_title(names.get(metric, metric), fontsize=10)
        if values.size <= MAX_ANNOTATED_CELLS:
            finite = values[np.isfinite(values)]
            lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
            for i in range(shape[0]):
                for j in range(shape[1]):
                    text = "empty" if friction and empty[i, j] else f"{values[i, j]:.3g}"
                    bright = hi > lo and values[i, j] > lo + 0.6 * (hi - lo)  # viridis is light there
                    ax.text(i, j, text, ha="center", va="center", fontsize=6.5, color="black" if bright else "white")
        crossed = np.argwhere(off)
        if len(crossed):
            ax.plot(crossed[:, 0], crossed[:, 1], "x", color="red", ms=10, mew=1.5)
    for ax in list(grid.flat)[len(metrics):]:
        ax.axis("off")
    fig.suptitle(_title(result) + ("; red crosses: a contact off the ground" if off.any() else ""))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def _panels_names() -> list[tuple[str, str]]:
    return [("horizontal_area", "ellipsoid: horizontal area (m/s²)²"),
            ("torque_horizontal_area", "torque set: horizontal area (m/s²)²"),
            ("torque_guaranteed_acceleration", "torque set: guaranteed acceleration (m/s²)"),
            ("torque_level_cut_guaranteed_acceleration", "torque set, level cut: guaranteed (m/s²)"),
            ("friction_horizontal_area", "friction set: horizontal area (m/s²)²"),
            ("friction_guaranteed_acceleration", "friction set: guaranteed acceleration (m/s²)")]


# ---------------------------------------------------------------------------------------------- side by side
def _ellipse_points(A: np.ndarray, centre: np.ndarray, n: int = 200) -> np.ndarray:
    """Points (n x 2) of the ellipse ``{centre + d : d^T A^-1 d = 1}``."""
    w, V = np.linalg.eigh(A)
    t = np.linspace(0.0, 2.0 * math.pi, n)
    return (centre[:, None] + (V * np.sqrt(np.maximum(w, 0.0))) @ np.vstack((np.cos(t), np.sin(t)))).T


def _skeleton(result: StudyResult, q: np.ndarray, contacts: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Segments (n x 2 x 2, m) from each joint to its parent joint (and to the contact frames) at ``q``,
    in the plane of the sketch: world (x, y) for a planar chain, the side view (x, z) otherwise; and
    the contact points (c x 2)."""
    robot = result.robot.base
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    plane = [0, 1] if result.spec.robot.planar is not None else [0, 2]
    segments = []
    first = 2 if robot.floating_base else 1  # the segment from the world origin to a free base is no limb
    for j in range(first, model.njoints):
        start = data.oMi[model.parents[j]].translation  # oMi[0], the world, is the identity
        segments.append((start[plane], data.oMi[j].translation[plane]))
    ends = [c.frame for c in contacts]
    if result.spec.robot.planar is not None and model.existFrame("tip"):
        ends.append("tip")
    points = []
    for frame in ends:
        fid = model.getFrameId(frame)
        joint = model.frames[fid].parentJoint
        segments.append((data.oMi[joint].translation[plane], data.oMf[fid].translation[plane]))
        if frame in {c.frame for c in contacts}:
            points.append(data.oMf[fid].translation[plane])
    return np.array(segments).reshape(-1, 2, 2), np.array(points).reshape(-1, 2)


def _side_by_side(result: StudyResult, path: Path) -> Path:
    plt = _pyplot()
    table, cases, geometry = result.table, result.cases, result.geometry
    planar = result.spec.robot.planar is not None
    n = len(cases)
    columns = min(n, 4)
    rows = math.ceil(n / columns)
    fig, grid = plt.subplots(rows, columns, figsize=(4.4 * columns, 4.6 * rows), constrained_layout=True,
                             squeeze=False)
    # One scale for every panel, so that the cases compare by eye.
    extent = 0.0
    for geo in geometry:
        outlines = [_ellipse_points(geo.ellipse, geo.center), geo.zonotope]
        if geo.friction is not None and len(geo.friction):
            outlines.append(geo.friction)
        extent = max(extent, max(float(np.abs(p).max()) for p in outlines if len(p)))
    extent = 1.08 * extent if extent > 0.0 else 1.0
    for ax, case, geo, row in zip(grid.flat, cases, geometry, table):
        if len(geo.zonotope) >= 3:
            closed = np.vstack((geo.zonotope, geo.zonotope[:1]))
            ax.fill(closed[:, 0], closed[:, 1], color="tab:orange", alpha=0.25, lw=0)
            ax.plot(closed[:, 0], closed[:, 1], color="tab:orange", lw=1.4, label="torque set, projection")
        if len(geo.level_cut) >= 2 and not planar:  # a planar chain's level cut is its whole polygon
            closed = np.vstack((geo.level_cut, geo.level_cut[:1]))
            ax.plot(closed[:, 0], closed[:, 1], color="tab:green", lw=1.2, ls="-.", label="torque set, level cut")
        if geo.friction is not None and len(geo.friction) >= 3:
            closed = np.vstack((geo.friction, geo.friction[:1]))
            ax.fill(closed[:, 0], closed[:, 1], color="tab:purple", alpha=0.3, lw=0)
            ax.plot(closed[:, 0], closed[:, 1], color="tab:purple", lw=1.2, label="friction set")
        ellipse = _ellipse_points(geo.ellipse, geo.center)
        ax.plot(ellipse[:, 0], ellipse[:, 1], color="tab:blue", lw=1.2, ls="--", label="ellipse")
        guaranteed = float(row["torque_guaranteed_acceleration"])
        if guaranteed > 0.0:
            t = np.linspace(0.0, 2.0 * math.pi, 120)
            ax.plot(guaranteed * np.cos(t), guaranteed * np.sin(t), color="tab:orange", lw=0.8, ls=":",
                    label="guaranteed (torque set)")
        ax.plot([0], [0], "k+", ms=8)
        ax.set_xlim(-extent, extent)
        ax.set_ylim(-extent, extent)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        title = case.label + (f"\n(off the ground: {', '.join(case.off_ground)})" if case.off_ground else "")
        ax.set_title(title, fontsize=9, color="red" if case.off_ground else "black")
        ax.set_xlabel("CoM acceleration x (m/s²)", fontsize=8)
        ax.set_ylabel("y (m/s²)", fontsize=8)
        ax.legend(fontsize=6, loc="upper right")
        numbers = [f"ellipse area {row['horizontal_area']:.4g}", f"torque set area {row['torque_horizontal_area']:.4g}",
                   (f"guaranteed {row['torque_guaranteed_acceleration']:.3g} "
                    f"(level {row['torque_level_cut_guaranteed_acceleration']:.3g})"),
                   f"s_in {row['s_in']:.3g}, s_out {row['s_out']:.3g}"]
        if "friction_horizontal_area" in (table.dtype.names or ()):
            numbers.append("friction set empty" if row["friction_empty"] else
                           f"friction area {row['friction_horizontal_area']:.4g}, "
                           f"guar. {row['friction_guaranteed_acceleration']:.3g}")
        # under the x label, outside the axes: never over a set (constrained_layout makes room)
        ax.annotate("\n".join(numbers), xy=(0.0, 0.0), xycoords="axes fraction", xytext=(0.0, -40.0),
                    textcoords="offset points", ha="left", va="top", fontsize=6.5)
        segments, points = _skeleton(result, case.q, case.contacts)
        if len(segments):
            inset = ax.inset_axes([0.01, 0.66, 0.3, 0.32])
            for (a, b) in segments:
                inset.plot([a[0], b[0]], [a[1], b[1]], "k-", lw=1.2)
            if len(points):
                inset.plot(points[:, 0], points[:, 1], "r^", ms=4)
            inset.set_aspect("equal", adjustable="datalim")
            inset.set_xticks([])
            inset.set_yticks([])
    for ax in list(grid.flat)[n:]:
        ax.axis("off")
    fig.suptitle(_title(result))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def _bars(result: StudyResult, path: Path) -> Path:
    plt = _pyplot()
    table = result.table
    metrics = ["horizontal_area", "torque_horizontal_area", "torque_guaranteed_acceleration",
               "torque_level_cut_guaranteed_acceleration"]
    if result.spec.friction is not None:
        metrics += ["friction_horizontal_area", "friction_guaranteed_acceleration"]
    fig, grid = plt.subplots(len(metrics), 1, figsize=(max(8.0, 0.25 * len(table)), 2.6 * len(metrics)),
                             constrained_layout=True, squeeze=False)
    x = np.arange(len(table))
    names = dict(_panels_names())
    for ax, metric in zip(grid.flat, metrics):
        colours = ["0.6" if off else "tab:blue" for off in table["off_ground"]]
        ax.bar(x, np.nan_to_num(_finite(table[metric])), color=colours)
        ax.set_title(names.get(metric, metric), fontsize=9)
        ax.set_xticks(x, table["label"], rotation=90, fontsize=6)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(_title(result) + "; grey: a contact off the ground")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


__all__ = ["MAX_PANELS", "draw_study"]
