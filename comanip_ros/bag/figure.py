"""The analysis figure: horizontal area and radii over time, contact phases shaded, thresholds drawn;
with the torque-limit set or the friction set (``feasible_set``) a third panel: its guaranteed
horizontal accelerations (projection and level cut) and their thresholds, empty friction sets marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _phases(t, contacts):
    """(start, end, contact set) of each run of equal contact sets."""
    phases, start = [], 0
    for i in range(1, len(t) + 1):
        if i == len(t) or contacts[i] != contacts[start]:
            end = t[i] if i < len(t) else t[-1]
            phases.append((t[start], end, contacts[start]))
            start = i
    return phases


def plot_analysis(path: Path, rows, config, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [i for i, s in enumerate(rows.status) if s == "ok"]
    feasible = getattr(rows, "feasible", False)
    friction = bool(getattr(rows, "friction_every", 0))
    third = feasible or friction
    fig, axes = plt.subplots(3 if third else 2, 1, sharex=True, figsize=(10, 9.0 if third else 6.5),
                             constrained_layout=True)
    ax_area, ax_radii = axes[0], axes[1]
    if ok:
        t = np.array([rows.t[i] for i in ok])
        numbers = rows.numbers[ok]
        labels = rows.contact_labels()
        contacts = [labels[i] for i in ok]
        palette = plt.get_cmap("Pastel1").colors
        sets = list(dict.fromkeys(contacts))
        for start, end, cset in _phases(t, contacts):
            color = palette[sets.index(cset) % len(palette)]
            for ax in axes:
                ax.axvspan(start, end, color=color, alpha=0.6, lw=0)
        handles = [plt.Rectangle((0, 0), 1, 1, color=palette[k % len(palette)], alpha=0.6) for k in range(len(sets))]
        labels = [("contacts: " + s.replace("|", ", ")) if s else "no contact" for s in sets]
        ax_area.plot(t, numbers[:, 10], color="black", lw=1.4, label="horizontal area (ellipse)")
        if feasible:
            from .replay import FEASIBLE_NUMBERS

            column = {name: 12 + j for j, name in enumerate(FEASIBLE_NUMBERS)}
            ax_area.plot(t, numbers[:, column["feasible_area"]], color="tab:orange", lw=1.2,
                         label="horizontal area (torque-limit set)")
            ax_g = axes[2]
            ax_g.plot(t, numbers[:, column["guaranteed_acceleration"]], color="tab:orange", lw=1.3,
                      label="projection")
            cut = numbers[:, column["level_cut_guaranteed_acceleration"]]
            ax_g.plot(t, np.where(np.isfinite(cut), cut, np.nan), color="tab:purple", lw=1.1,
                      label="level cut (CoM height held)")
            for value, name, color in ((config.guaranteed_acceleration_warn, "WARN", "orange"),
                                       (config.guaranteed_acceleration_error, "ERROR", "red")):
                if value:
                    ax_g.axhline(value, color=color, ls="--", lw=1.2, label=f"{name} threshold ({value:g})")
            ax_g.axhline(0.0, color="grey", lw=0.8)
            ax_g.legend(loc="upper right", fontsize=8)
        if friction:
            from .replay import FRICTION_NUMBERS

            column = {name: 12 + j for j, name in enumerate(FRICTION_NUMBERS)}
            got = np.isfinite(numbers[:, column["friction_area"]])
            ax_area.plot(t[got], numbers[got, column["friction_area"]], color="tab:green", lw=1.2, marker=".", ms=3,
                         label="horizontal area (friction set)")
            ax_g = axes[2]
            ax_g.plot(t[got], numbers[got, column["friction_guaranteed_acceleration"]], color="tab:green", lw=1.3,
                      marker=".", ms=3, label="friction set: projection")
            cut = numbers[got, column["friction_level_cut_guaranteed_acceleration"]]
            ax_g.plot(t[got], np.where(np.isfinite(cut), cut, np.nan), color="tab:olive", lw=1.1,
                      label="friction set: level cut (CoM height held)")
            empty = got & (numbers[:, column["friction_empty"]] > 0.5)
            if empty.any():
                ax_g.plot(t[empty], np.zeros(empty.sum()), "rx", ms=6, label="empty: a contact cannot be kept")
            for value, name, color in ((config.guaranteed_acceleration_warn, "WARN", "orange"),
                                       (config.guaranteed_acceleration_error, "ERROR", "red")):
                if value:
                    ax_g.axhline(value, color=color, ls="--", lw=1.2, label=f"{name} threshold ({value:g})")
            ax_g.axhline(0.0, color="grey", lw=0.8)
            ax_g.legend(loc="upper right", fontsize=8)
        for value, name, color in ((config.area_warn, "WARN", "orange"), (config.area_error, "ERROR", "red")):
            if value:
                ax_area.axhline(value, color=color, ls="--", lw=1.2, label=f"{name} threshold ({value:g})")
        for k, color in enumerate(("tab:red", "tab:green", "tab:blue")):
            ax_radii.plot(t, numbers[:, k], color=color, lw=1.2, label=f"radius {k + 1}")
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
