"""PNG pictures of the grasp wrench space (matplotlib, Agg backend, no pyplot state).

Drawing only: the projected hulls, epsilon and the worst wrench come from
``solvers`` (see :mod:`service.domain_plots`). Each call builds its own Figure and
Agg canvas, so concurrent requests in the thread pool share nothing.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from graspq.solvers.projection import ProjectedHull

DPI = 100
HULL_COLOR = "#4a7fb5"
BALL_COLOR = "#d62728"
PROJ_BALL_COLOR = "#9467bd"
WORST_COLOR = "#2ca02c"


def _panel(ax, hull: ProjectedHull, epsilon: float, worst_part: np.ndarray | None,
           labels: tuple[str, str, str], title: str, fontsize: float) -> None:
    P = hull.points
    radius = float(np.linalg.norm(P, axis=1).max(initial=0.0)) or 1.0
    if len(hull.triangles):
        poly = Poly3DCollection(P[hull.triangles], facecolor=HULL_COLOR, edgecolor="#1f3f5f",
                                linewidths=0.3, alpha=0.18)
        ax.add_collection3d(poly)
    ax.scatter(P[:, 0], P[:, 1], P[:, 2], s=4, color="#1f3f5f", depthshade=False,
               label="projected primitive wrenches")
    u, v = np.mgrid[0:2 * np.pi:24j, 0:np.pi:12j]
    sphere = np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)
    if hull.epsilon > max(epsilon, 0.0):  # always >= epsilon_l1; drawn when larger
        ax.plot_wireframe(*(hull.epsilon * c for c in sphere), color=PROJ_BALL_COLOR, linewidth=0.4,
                          linestyles="dashed", label="largest ball in this projection")
    if epsilon > 0:
        ax.plot_wireframe(*(epsilon * c for c in sphere), color=BALL_COLOR, linewidth=0.6,
                          label="epsilon ball (radius epsilon_l1)")
    if worst_part is not None and np.all(np.isfinite(worst_part)) and np.linalg.norm(worst_part) > 0:
        d = worst_part * radius
        ax.quiver(0, 0, 0, d[0], d[1], d[2], color=WORST_COLOR, linewidth=2, arrow_length_ratio=0.15,
                  label="worst disturbance direction (its part here)")
    ax.scatter([0], [0], [0], s=12, color="k", marker="+")
    ax.set_xlim(-radius, radius)
    ax.set_ylim(-radius, radius)
    ax.set_zlim(-radius, radius)
    ax.set_box_aspect((1, 1, 1))
    for setter, text in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), labels):
        setter(text, fontsize=fontsize * 0.85, labelpad=0)
    ax.tick_params(labelsize=fontsize * 0.7, pad=0)
    ax.set_title(title, fontsize=fontsize)


def wrench_space_png(force: ProjectedHull, torque: ProjectedHull, epsilon: float,
                     worst_wrench: np.ndarray | None, width: int, height: int) -> bytes:
    """Two 3-D panels side by side, force space and (scaled) torque space, as a PNG of
    exactly ``width`` x ``height`` pixels.

    Each panel: the hull of the projected primitive wrenches, the epsilon ball (the
    projection of the 6-D ball of radius epsilon_l1 is the 3-D ball of that radius)
    dashed, the largest ball inside the projection itself (radius epsilon_force or
    epsilon_torque, never smaller), and the worst disturbance direction's part in that
    space, scaled to the hull's largest radius. ``worst_wrench``: the 6-vector [force; torque / rho] or None.
    """
    fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    fontsize = float(np.clip(min(width / 2, height) / 40, 5, 14))
    worst = None if worst_wrench is None else np.asarray(worst_wrench, float)
    panels = ((force, ("f_x", "f_y", "f_z"), "force space", slice(0, 3), "epsilon_force"),
              (torque, ("tau_x / rho", "tau_y / rho", "tau_z / rho"), "torque space", slice(3, 6),
               "epsilon_torque"))
    for i, (hull, labels, name, part, eps_name) in enumerate(panels):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        title = f"GWS on {name}\n{eps_name} = {hull.epsilon:.4g}, epsilon_l1 = {epsilon:.4g}"
        _panel(ax, hull, epsilon, None if worst is None else worst[part], labels, title, fontsize)
        if i == 0:
            handles, labels_ = ax.get_legend_handles_labels()
    fig.legend(handles, labels_, loc="lower center", ncol=2, fontsize=fontsize * 0.75, frameon=False)
    fig.subplots_adjust(left=0.0, right=0.96, bottom=0.17, top=0.85, wspace=0.1)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
