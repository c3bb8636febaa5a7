"""The paper's figures (Azad, Babic, Mistry, ICRA 2017), drawn from this package's computations.

- **Fig. 1**: the 4-, 5-, 7- and 10-link planar chains (:mod:`comanip_ros.core.planar`) in a random
  configuration with random torque limits, free and with the end point fixed: the exact set of CoM
  accelerations of the torque box (a polygon, :class:`~comanip_ros.feasible.zonotope.Zonogon`) and the
  torque-limit ellipse (17) that contains it.
- **Fig. 2**: the five-link chain standing in a vertical plane on one unilateral contact with
  friction (``mu = 0.5``) at its first link, gravity on, three velocities: the torque-limit set, the
  friction set (what keeps the foot on the ground without slipping) and the ellipse (17). Velocity
  moves the ellipse and the sets; the friction cone, drawn in CoM-acceleration space as
  ``g + cone / m`` (the contact force is the only external force besides gravity), stays.
- **Fig. 3**: a four-link chain standing on both ends (two point contacts, ``mu = 0.5``: double
  support), three velocities: the friction set, limited by each contact's cone, changes shape with
  velocity while the ellipse only moves; the cone of the total contact force is drawn too.
- **Fig. 4**: the five-link chain in two configurations, every torque limit 1, no gravity, no
  velocity: the torque polygon with its ellipse (17), and the CoM accelerations of the torques in
  the box whose joint accelerations (4) also have ``|qddot| <= 1`` and ``|qddot| <= 3`` (Euclidean
  norm) beside the joint-acceleration ellipses (19)-(21) of ``Wq = I`` and ``Wq = I/9``. Those two
  sets are convex but not polygons: their boundaries come from support functions, one small convex
  programme per direction (:func:`acceleration_limited_support`).

Every panel prints the sets' areas and the ellipse's tightness ``s_in`` (the ellipse scaled by it
fits inside the set) and ``s_out`` (scaled by it, it contains the set). Drawing needs matplotlib
(the ``bag`` extra).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pinocchio as pin

from ..core import Contact, Weighting
from ..core.planar import planar_chain, standing_chain
from ..feasible.evaluation import ManipulabilityAnalyzer
from ..feasible.wrench_cone import ContactFriction
from ..feasible.zonotope import Zonogon, torque_zonotope

#: Directions (over the full turn) of the support-function boundaries of Fig. 4's sets.
DIRECTIONS = 360


@dataclass
class Panel:
    """One panel: what it draws (2-D, m/s^2) and the numbers it prints."""

    title: str
    q: np.ndarray  # the chain's configuration (rad), for the sketch of its posture
    links: int
    end_fixed: bool
    polygons: list = field(default_factory=list)  # (vertices (n, 2), label, colour)
    ellipses: list = field(default_factory=list)  # (A (2, 2), centre (2,), label, colour)
    numbers: dict = field(default_factory=dict)  # name -> value
    cone: Optional[tuple] = None  # the friction cone drawn: (apex g (2,), half-slope mu), in m/s^2

    def line(self) -> str:
        values = ", ".join(f"{k} {v:.4g}" for k, v in self.numbers.items())
        return f"{self.title}: {values}"


# ---------------------------------------------------------------------------- the sets

def numbers_below(ax, lines: list) -> None:
    """A panel's numbers under its x label, in two columns when there are more than four: outside the
    axes, so that they never hide part of a set (constrained_layout makes room for them)."""
    if len(lines) > 4:
        half = (len(lines) + 1) // 2
        width = max(len(line) for line in lines[:half]) + 3
        lines = [f"{a:<{width}}{b}" for a, b in zip(lines[:half], lines[half:] + [""])]
    ax.annotate("\n".join(lines), xy=(0.0, 0.0), xycoords="axes fraction", xytext=(0.0, -40.0),
                textcoords="offset points", ha="left", va="top", fontsize=6.5, family="monospace")

def ellipse_scales(A: np.ndarray, h: np.ndarray, directions: np.ndarray, points: np.ndarray) -> tuple[float, float]:
    """``(s_in, s_out)`` of the ellipse ``{d : d^T A^-1 d <= 1}`` against a convex set around the
    same centre, given by its support values ``h`` in the unit ``directions`` (rows) and its boundary
    ``points`` (relative to the centre): ``s_in = min h(u) / sqrt(u^T A u)``, and ``s_out`` the largest
    ellipse norm of a boundary point."""
    s_in = float(np.min(h / np.sqrt(np.einsum("ij,jk,ik->i", directions, A, directions))))
    s_out = float(np.sqrt(np.max(np.einsum("ij,jk,ik->i", points, np.linalg.inv(A), points))))
    return s_in, s_out


def joint_acceleration_map(robot, q: np.ndarray) -> np.ndarray:
    """``Jq = M^-1 B`` (nv x k) of a chain without contacts: joint accelerations per unit torque (4)."""
    M = pin.crba(robot.model, robot.model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    return np.linalg.solve(M, np.eye(robot.nv)[:, robot.actuated_dofs])


def acceleration_limited_support(Jtau: np.ndarray, Jq: np.ndarray, tau_max: np.ndarray, limit: float,
                                 directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Support of ``{Jtau tau : |tau_i| <= tau_max_i, |Jq tau| <= limit}`` (zero gravity and velocity):
    for each unit direction ``d`` (rows), ``max d . Jtau tau`` over the torque box and the ball of
    joint accelerations, a convex programme solved by SLSQP from the box's centre (convex: its KKT
    point is the maximum). Returns ``(h (n,), support points (n, 2), their torques (n, k))``."""
    from scipy.optimize import minimize

    bounds = [(-t, t) for t in tau_max]
    G = Jq.T @ Jq
    constraint = {"type": "ineq", "fun": lambda tau: limit * limit - tau @ G @ tau, "jac": lambda tau: -2.0 * G @ tau}
    h, points = np.empty(len(directions)), np.empty((len(directions), Jtau.shape[0]))
    taus = np.empty((len(directions), len(tau_max)))
    tau = np.zeros(len(tau_max))
    for k, d in enumerate(directions):
        c = Jtau.T @ d
        result = minimize(lambda t, c=c: -c @ t, tau, jac=lambda t, c=c: -c, bounds=bounds, constraints=[constraint],
                          method="SLSQP", options={"ftol": 1e-12, "maxiter": 200})
        tau = result.x  # the next direction starts from here: neighbours have close optima
        points[k], h[k], taus[k] = Jtau @ tau, c @ tau, tau
    return h, points, taus


def _shoelace(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


# ---------------------------------------------------------------------------- the figures' panels
def _zonogon(Jtau: np.ndarray, tau_max: np.ndarray, center: np.ndarray, A: np.ndarray) -> Zonogon:
    """The torque-limit set of a chain's two in-plane rows (``Jtau`` 2 x k): a zonogon (m/s^2)."""
    z = torque_zonotope(Jtau, tau_max, center, A)
    assert isinstance(z, Zonogon)  # 2 x k rows: the 2-D set
    return z


def figure_1_panels(seed: int = 2017) -> list[Panel]:
    """Fig. 1: the chains of 4, 5, 7 and 10 links, free and with the end point fixed (eight panels)."""
    rng = np.random.default_rng(seed)
    panels = []
    for links in (4, 5, 7, 10):
        tau_max = rng.uniform(0.5, 2.0, links - 1)
        robot = planar_chain(links, tau_max)
        q = robot.random_configuration(rng, joint_range=0.5 * math.pi)
        for end_fixed in (False, True):
            contacts = (Contact("tip", "point"),) if end_fixed else ()
            e = ManipulabilityAnalyzer(robot, contacts, "torque_limits").compute(q)
            A = e.matrix[:2, :2]
            z = _zonogon(e.Jtau[:2], tau_max, e.center[:2], A)
            panel = Panel(f"{links} links, end point {'fixed' if end_fixed else 'free'}", q, links, end_fixed)
            panel.polygons.append((z.vertices - z.center, "torque-limit set (exact)", "tab:orange"))
            panel.ellipses.append((A, np.zeros(2), "ellipse (17)", "tab:blue"))
            panel.numbers = {"polygon area": z.area, "ellipse area": math.pi * math.sqrt(max(np.linalg.det(A), 0.0)),
                             "s_in": z.s_in, "s_out": z.s_out}
            panels.append(panel)
    return panels


#: Fig. 4's two configurations of the five-link chain (rad): a curl and a zig-zag.
FIGURE_4_CONFIGURATIONS = (np.array([1.0, 0.8, -0.9, 1.1, 0.9]), np.array([1.3, -1.2, 1.4, -1.3, 1.2]))


def figure_4_panels(configurations=FIGURE_4_CONFIGURATIONS) -> list[Panel]:
    """Fig. 4: the five-link chain in each configuration (two panels per configuration: the torque
    polygon and its ellipse (17); the joint-acceleration-limited sets and their ellipses)."""
    robot = planar_chain(5)
    tau_max = np.ones(4)
    angles = np.linspace(0.0, 2 * math.pi, DIRECTIONS, endpoint=False)
    directions = np.column_stack((np.cos(angles), np.sin(angles)))
    panels = []
    for n, q in enumerate(configurations, start=1):
        e = ManipulabilityAnalyzer(robot, (), "torque_limits").compute(q)
        A = e.matrix[:2, :2]
        Jtau = e.Jtau[:2]
        z = _zonogon(Jtau, tau_max, e.center[:2], A)
        torque = Panel(f"configuration {n}: torque limits", q, 5, False)
        torque.polygons.append((z.vertices - z.center, "torque-limit set (exact)", "tab:orange"))
        torque.ellipses.append((A, np.zeros(2), "ellipse (17)", "tab:blue"))
        torque.numbers = {"polygon area": z.area, "ellipse area": math.pi * math.sqrt(np.linalg.det(A)),
                          "s_in": z.s_in, "s_out": z.s_out}
        accel = Panel(f"configuration {n}: joint accelerations", q, 5, False)
        Jq = joint_acceleration_map(robot, q)
        for limit, weights, colour in ((1.0, 1.0, "tab:green"), (3.0, 1.0 / 9.0, "tab:purple")):
            Ew = ManipulabilityAnalyzer(robot, (), Weighting("joint_accelerations", joint_weights=weights)).compute(q)
            Aw = Ew.matrix[:2, :2]
            h, points, _ = acceleration_limited_support(Jtau, Jq, tau_max, limit, directions)
            s_in, s_out = ellipse_scales(Aw, h, directions, points)
            accel.polygons.append((points, f"|tau| <= 1 and |qddot| <= {limit:g}", colour))
            accel.ellipses.append((Aw, np.zeros(2), f"ellipse, Wq = {'I' if weights == 1 else 'I/9'}", colour))
            ellipse_area = math.pi * math.sqrt(np.linalg.det(Aw))
            accel.numbers.update({f"|qddot|<={limit:g} area": _shoelace(points),
                                  f"Wq={'I' if weights == 1 else 'I/9'} ellipse area": ellipse_area,
                                  f"s_in({limit:g})": s_in, f"s_out({limit:g})": s_out})
        panels += [torque, accel]
    return panels


#: The standing chains' friction: mu 0.5 as in the paper, a fine pyramid (the chain's forces are planar).
STANDING_FRICTION = ContactFriction(mu=0.5, faces=32)
#: Their three velocities: at rest, then a joint-velocity pattern at this speed and twice it (rad/s).
STANDING_SPEED = 3.0
FIGURE_2_CONFIGURATION = np.array([0.0, 0.0, -1.35, 0.35, -0.3, 0.45, -0.35])  # base x, z; ankle; joints
FIGURE_2_VELOCITY = np.array([0.0, 0.0, 0.3, -0.8, 1.0, -0.6, 0.9])


def _arch() -> np.ndarray:
    """A configuration of the standing four-link chain with both ends on the ground (z = 0)."""
    from scipy.optimize import brentq

    first = (-1.2, 1.1, 0.7)

    def tip_height(last: float) -> float:
        return float(-np.sin(np.cumsum([*first, last])).sum())

    return np.array([0.0, 0.0, *first, brentq(tip_height, -0.5, 1.0)])


def _xz(A: np.ndarray) -> np.ndarray:
    """The x, z block of a 3 x 3 matrix (the vertical plane the standing chains move in)."""
    return A[np.ix_((0, 2), (0, 2))]


def _standing_panels(robot, q: np.ndarray, contacts: tuple, velocity: np.ndarray, name: str) -> list[Panel]:
    """Three panels (at rest, moving, moving twice as fast: velocity acts quadratically) of a
    standing chain in ``contacts``."""
    angles = np.linspace(0.0, 2 * math.pi, DIRECTIONS // 2, endpoint=False)
    directions = np.column_stack((np.cos(angles), np.zeros_like(angles), np.sin(angles)))
    analyzer = ManipulabilityAnalyzer(robot, contacts, "torque_limits", frictions=STANDING_FRICTION)
    g = robot.model.gravity.linear[[0, 2]]
    panels = []
    for scale, label in ((0.0, "at rest"), (1.0, "moving"), (2.0, "moving twice as fast")):
        e = analyzer.compute(q, STANDING_SPEED * scale * velocity)
        z = _zonogon(e.Jtau[[0, 2]], robot.torque_limits(), e.center[[0, 2]], _xz(e.matrix))
        friction = e.friction
        panel = Panel(f"{name}, {label}", q, len(q) - 2, len(contacts) > 1)
        panel.cone = (g, STANDING_FRICTION.mu)  # in CoM-acceleration space: apex g, half-slope mu
        panel.polygons.append((z.vertices, "torque-limit set", "tab:orange"))
        panel.ellipses.append((_xz(e.matrix), e.center[[0, 2]], "ellipse (17)", "tab:blue"))
        numbers = {"ellipse area": math.pi * math.sqrt(max(np.linalg.det(_xz(e.matrix)), 0.0)),
                   "torque set area": z.area}
        if friction.empty:
            numbers["friction set area"] = 0.0
        else:
            points = friction.support_points(directions)[:, [0, 2]]
            panel.polygons.append((points, "friction set (contacts kept)", "tab:green"))
            numbers["friction set area"] = _shoelace(points)
        numbers["centre x"], numbers["centre z"] = float(e.center[0]), float(e.center[2])
        panel.numbers = numbers
        panels.append(panel)
    return panels


def figure_2_panels() -> list[Panel]:
    """Fig. 2: the five-link standing chain on its foot, three velocities."""
    return _standing_panels(standing_chain(5), FIGURE_2_CONFIGURATION, (Contact("foot", "point"),),
                            FIGURE_2_VELOCITY, "one foot")


def figure_3_panels() -> list[Panel]:
    """Fig. 3: the four-link standing chain on both ends (double support), three velocities."""
    velocity = np.array([0.0, 0.0, 0.4, -1.0, 1.2, -0.5])  # projected onto the two contacts by the analyzer
    return _standing_panels(standing_chain(4), _arch(), (Contact("foot", "point"), Contact("tip", "point")),
                            velocity, "double support")


# ---------------------------------------------------------------------------- drawing
def _ellipse_points(A: np.ndarray, centre: np.ndarray, n: int = 200) -> np.ndarray:
    w, V = np.linalg.eigh(A)
    t = np.linspace(0.0, 2 * math.pi, n)
    return centre[:, None] + (V * np.sqrt(np.maximum(w, 0.0))) @ np.vstack((np.cos(t), np.sin(t)))


def _chain_points(q: np.ndarray, plane: str = "xy") -> np.ndarray:
    """The joints' positions of a chain: in the xy plane (the free chains), or standing in the xz
    plane (``q`` then starts with the base's x and z; joints about y turn x towards -z)."""
    if plane == "xy":
        angles = np.cumsum(q)
        return np.vstack((np.zeros(2), np.cumsum(np.column_stack((np.cos(angles), np.sin(angles))), axis=0)))
    angles = np.cumsum(q[2:])
    steps = np.column_stack((np.cos(angles), -np.sin(angles)))
    return np.vstack((q[:2], q[:2] + np.cumsum(steps, axis=0)))


def draw(panels: list[Panel], path: Path, title: str, columns: int, plane: str = "xy") -> Path:
    """The panels in a grid of ``columns``; each with a sketch of the chain's posture (``plane``:
    ``xy`` for the free chains, ``xz`` for the standing ones, whose friction cone is drawn too)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 4.2 * rows), constrained_layout=True,
                             squeeze=False)
    for ax, panel in zip(axes.flat, panels):
        for vertices, label, colour in panel.polygons:
            closed = np.vstack((vertices, vertices[:1]))
            ax.fill(closed[:, 0], closed[:, 1], color=colour, alpha=0.25, lw=0)
            ax.plot(closed[:, 0], closed[:, 1], color=colour, lw=1.5, label=label)
        for A, centre, label, colour in panel.ellipses:
            e = _ellipse_points(A, centre)
            ax.plot(e[0], e[1], color=colour, lw=1.2, ls="--", label=label)
        ax.plot([0], [0], "k+", ms=8)
        cone = panel.cone
        if cone is not None:  # its lines from the apex g, as far as the sets reach
            (gx, gz), mu = cone
            reach = 1.1 * max(float(np.abs(np.vstack([v for v, _, _ in panel.polygons])).max()), 1.0)
            for side in (-1.0, 1.0):
                ax.plot([gx, gx + side * mu * reach], [gz, gz + reach], color="grey", lw=1.0, ls=":")
            ax.plot([gx], [gz], "v", color="grey", ms=5, label="friction cone, from g")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.set_title(panel.title, fontsize=10)
        ax.set_xlabel("CoM acceleration x (m/s²)", fontsize=8)
        ax.set_ylabel("z (m/s²)" if plane == "xz" else "y (m/s²)", fontsize=8)
        ax.legend(fontsize=6.5, loc="upper right")
        inset = ax.inset_axes([0.01, 0.7, 0.28, 0.28])
        chain = _chain_points(panel.q, plane)
        inset.plot(chain[:, 0], chain[:, 1], "k-o", ms=2.5, lw=1.5)
        inset.plot([0], [0], "ks", ms=5)
        if panel.end_fixed:
            inset.plot(chain[-1, 0], chain[-1, 1], "r^", ms=6)
        inset.set_aspect("equal")
        inset.set_xticks([])
        inset.set_yticks([])
        numbers_below(ax, [f"{k} {v:.3g}" for k, v in panel.numbers.items()])
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


#: The paper's figures this module draws, and the file each goes to.
FIGURES = (1, 2, 3, 4)


def figure_file(number: int) -> str:
    """The file figure ``number`` is drawn to in the output folder."""
    return f"fig{number}.png"


def draw_figures(out: Path, which=FIGURES) -> list[tuple[Path, list[Panel]]]:
    """Draw the figures asked for into ``out`` (``fig1.png`` ... ``fig4.png``); their panels."""
    out = Path(out)
    made = []
    if 1 in which:
        panels = figure_1_panels()
        made.append((draw(panels, out / figure_file(1), "Fig. 1: planar chains, torque-limit set and ellipse (17)", 4),
                     panels))
    if 2 in which:
        panels = figure_2_panels()
        made.append((draw(panels, out / figure_file(2), "Fig. 2: five-link chain on one unilateral contact with "
                          "friction (mu 0.5), three velocities", 3, plane="xz"), panels))
    if 3 in which:
        panels = figure_3_panels()
        made.append((draw(panels, out / figure_file(3), "Fig. 3: four-link chain on two unilateral contacts with "
                          "friction (mu 0.5), three velocities", 3, plane="xz"), panels))
    if 4 in which:
        panels = figure_4_panels()
        made.append((draw(panels, out / figure_file(4), "Fig. 4: five-link chain, torque and joint-acceleration limits",
                          2), panels))
    return made


__all__ = ["FIGURES", "FIGURE_4_CONFIGURATIONS", "Panel", "acceleration_limited_support", "draw", "draw_figures",
           "ellipse_scales", "figure_file", "figure_1_panels", "figure_2_panels", "figure_3_panels", "figure_4_panels",
           "joint_acceleration_map"]
