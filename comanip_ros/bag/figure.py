"""The analysis figure: horizontal area and radii over time, contact phases shaded, thresholds drawn."""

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
    fig, (ax_area, ax_radii) = plt.subplots(2, 1, sharex=True, figsize=(10, 6.5), constrained_layout=True)
    if ok:
        t = np.array([rows.t[i] for i in ok])
        numbers = rows.numbers[ok]
        labels = rows.contact_labels()
        contacts = [labels[i] for i in ok]
        palette = plt.get_cmap("Pastel1").colors
        sets = list(dict.fromkeys(contacts))
        for start, end, cset in _phases(t, contacts):
            color = palette[sets.index(cset) % len(palette)]
            for ax in (ax_area, ax_radii):
                ax.axvspan(start, end, color=color, alpha=0.6, lw=0)
        handles = [plt.Rectangle((0, 0), 1, 1, color=palette[k % len(palette)], alpha=0.6) for k in range(len(sets))]
        labels = [("contacts: " + s.replace("|", ", ")) if s else "no contact" for s in sets]
        ax_area.plot(t, numbers[:, 10], color="black", lw=1.4, label="horizontal area")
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
    ax_radii.set_xlabel("time (s)")
    ax_area.set_title(f"CoM dynamic manipulability{': ' + title if title else ''}")
    for ax in (ax_area, ax_radii):
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
