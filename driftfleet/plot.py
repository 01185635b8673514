"""`driftfleet plot`: the job map as a PNG for a report, drawn with matplotlib (Agg).

It draws the same layers as the HTML map (`workers.outputs.map_layers`): the current as
arrows coloured by speed (a dataset's too), the dataset's land, obstacles, every route in its
vehicle's colour with arrowheads along it, the vehicles' starts, targets labelled with their
ids and demands (skipped optional targets hollow and grey), and a legend with the objective,
the bound and q. Default size: 1600 x 1200 px at 200 dpi (8 x 6 in).

With a time (``--at``, layers built with ``at``) it draws the current at that time and a dot
per vehicle where it is then; a current that changes in time, drawn without one, is the
current at the mission start, and the title says so.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import ListedColormap

from driftfleet import limits

DEFAULT_SIZE_PX = (1600, 1200)
DEFAULT_DPI = 200
ARROW_SPACING = 0.09
"""Distance between two arrowheads on a route, as a fraction of the axes' width."""
SPEED_COLOURS = ListedColormap(colormaps["viridis"](np.linspace(0.0, 0.9, 256)), "speed")
"""Viridis up to 0.9 (as the HTML map): its palest yellow would vanish on the sea."""
_LABEL_OFFSETS = (
    (4, 3, "left", "bottom"),
    (-4, 3, "right", "bottom"),
    (4, -3, "left", "top"),
    (-4, -3, "right", "top"),
    (0, 5, "center", "bottom"),
    (0, -5, "center", "top"),
)
"""(dx, dy) in points and alignment of the candidate places for a target's label."""


LEGEND_VEHICLES = 20
"""Vehicles named in the legend; more would run off the picture (the map shows them all)."""


class PlotTimeError(ValueError):
    """A ``--at`` that names no time of the mission; ``code`` says what is wrong."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def _instant(text: str) -> datetime | None:
    try:
        return datetime.fromisoformat(text)
    except ValueError:
        return None


def at_seconds(text: str, start_time: str | None) -> float:
    """``--at`` in seconds after the mission start: a number of seconds, or an RFC 3339
    instant when the mission has a ``start_time``.

    Raises
    ------
    PlotTimeError
        ``invalid_time`` (neither), ``needs_start_time`` (an instant without a start),
        ``before_start`` or ``time_range`` (beyond the contract's time limit).
    """
    try:
        seconds = float(text)
    except ValueError:
        instant = _instant(text.strip())
        if instant is None or instant.tzinfo is None:
            raise PlotTimeError(
                "invalid_time",
                f"{text!r} is neither seconds after the mission start nor an RFC 3339 instant "
                "with an offset (e.g. 2026-06-01T06:30:00Z)",
            ) from None
        start = _instant(start_time) if start_time else None
        if start is None:
            raise PlotTimeError(
                "needs_start_time",
                f"the instant {text!r} needs the scenario's start_time; give seconds after the "
                "mission start instead",
            ) from None
        seconds = (instant - start).total_seconds()
    if not math.isfinite(seconds):
        raise PlotTimeError("invalid_time", f"{text!r} is not a finite number of seconds")
    if seconds < 0:
        raise PlotTimeError("before_start", f"{text!r} is before the mission start")
    if seconds > limits.MAX_TIME:
        raise PlotTimeError(
            "time_range", f"{text!r} is more than {limits.MAX_TIME:.0e} s after the start"
        )
    return seconds


def _when(seconds: float, start_time: str | None) -> str:
    """``t = h:mm:ss``, with the UTC instant when the mission has a ``start_time``."""
    text = f"t = {_clock(seconds)}"
    start = _instant(start_time) if start_time else None
    if start is not None:
        instant = start + timedelta(seconds=seconds)
        text += f" ({_utc(instant)})"
    return text


def _utc(instant: datetime) -> str:
    return instant.astimezone(UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


def _title(layers: dict[str, Any]) -> str:
    """The scenario's name, and on a second line at which time the picture is when time
    matters (a long name leaves no room for it on one)."""
    name = layers.get("name") or "driftfleet job"
    start = layers["legend"].get("start_time")
    at = layers.get("at")
    varying = bool(layers.get("time_dependent")) and layers.get("field") is not None
    if at is not None:
        what = "currents and vehicles" if varying else "vehicles"
        return f"{name}\n{what} at {_when(at['t'], start)}"
    if varying:
        return f"{name}\ncurrents at the mission start, {_when(0.0, start)}"
    return name


def _fmt(x: Any, digits: int) -> str:
    return "-" if x is None else f"{x:,.{digits}f}"


def _clock(seconds: float) -> str:
    t = round(seconds)
    return f"{t // 3600}:{t % 3600 // 60:02d}:{t % 60:02d}"


def _vehicle_label(route: dict[str, Any]) -> str:
    n = len(route["stops"])
    if not n:
        return f"{route['vehicle']} ({route['capability']}): idle"
    return (
        f"{route['vehicle']} ({route['capability']}): {n} target{'s' if n > 1 else ''}, "
        f"{_clock(route['travel_time'])}"
    )


def _route_arrows(ax: Any, xy: np.ndarray, colour: str) -> None:
    """Arrowheads every ARROW_SPACING of the axes' width along a route (in display space,
    so they are evenly spaced whatever the frame's units)."""
    screen = ax.transData.transform(xy)
    step = ARROW_SPACING * ax.bbox.width
    seg = np.diff(screen, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    walked = np.concatenate([[0.0], np.cumsum(length)])
    inverse = ax.transData.inverted()
    for at in np.arange(0.5 * step, walked[-1], step):
        k = min(int(np.searchsorted(walked, at, side="right")) - 1, len(seg) - 1)
        if length[k] == 0:
            continue
        t = (at - walked[k]) / length[k]
        tail = screen[k] + t * seg[k]
        head = tail + seg[k] / length[k] * 1e-3 * ax.bbox.width
        a, b = inverse.transform(tail), inverse.transform(head)
        ax.annotate(
            "",
            xy=b,
            xytext=a,
            zorder=4,
            arrowprops={
                "arrowstyle": "-|>,head_length=0.5,head_width=0.25",
                "color": colour,
                "lw": 0,
                "shrinkA": 0,
                "shrinkB": 0,
            },
        )


def _label_targets(
    ax: Any, fig: Any, targets: list[dict[str, Any]], fixed: list[Any], starts: list[list[float]]
) -> None:
    """Label each target with "id demands" where it overlaps the fewest labels (``fixed``
    ones, the vehicles', included) and markers (targets and vehicle ``starts``)."""
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    markers = ax.transData.transform([t["position"] for t in targets] + starts)
    placed = [label.get_window_extent(renderer) for label in fixed]
    for target, (mx, my) in zip(targets, markers, strict=False):
        text = f"{target['id']} {'·'.join(target['demands'])}"
        if target.get("skipped"):
            text += " (skipped)"
        best: tuple[float, Any] | None = None
        for dx, dy, ha, va in _LABEL_OFFSETS:
            label = ax.annotate(
                text,
                target["position"],
                xytext=(dx, dy),
                textcoords="offset points",
                ha=ha,
                va=va,
                fontsize=5.5,
                zorder=6,
                color="#777" if target.get("skipped") else "#111",
                fontstyle="italic" if target.get("skipped") else "normal",
            )
            box = label.get_window_extent(renderer)
            cost = sum(box.overlaps(b) for b in placed)
            cost += sum(1 for x, y in markers if box.contains(x, y) and (x, y) != (mx, my))
            if not (
                frame.x0 <= box.x0
                and box.x1 <= frame.x1
                and frame.y0 <= box.y0
                and box.y1 <= frame.y1
            ):
                cost += 100
            if best is None or cost < best[0]:
                if best is not None:
                    best[1].remove()
                best = (cost, label)
            else:
                label.remove()
            if cost == 0:
                break
        assert best is not None
        best[1].set_path_effects(_halo())
        placed.append(best[1].get_window_extent(renderer))


def _halo() -> list[Any]:
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=1.6, foreground="white")]


def draw(
    layers: dict[str, Any],
    out: str | Path,
    size_px: tuple[int, int] = DEFAULT_SIZE_PX,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Draw ``layers`` (from `workers.map_layers.map_layers`) into the PNG ``out``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, PathPatch
    from matplotlib.path import Path as MplPath

    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    FigureCanvasAgg(fig)  # Agg, whatever pyplot's backend: no display needed
    # Map on the left, legend column on the right.
    ax = fig.add_axes((0.08, 0.09, 0.62, 0.84))
    e = layers["extent"]
    ax.set_xlim(e[0], e[2])
    ax.set_ylim(e[1], e[3])
    ax.set_aspect(layers["aspect"])
    ax.set_xlabel(layers["axes"][0], fontsize=7)
    ax.set_ylabel(layers["axes"][1], fontsize=7)
    ax.tick_params(labelsize=6)
    ax.ticklabel_format(useOffset=False)  # latitudes in full, not "+5.43e1"
    ax.set_facecolor("#f7fbff")
    ax.grid(color="#e4e4e4", lw=0.5, zorder=0)
    fig.canvas.draw()  # fixes the axes' final box, which arrow spacing and labels depend on

    field = layers["field"]
    if field:
        xy = np.asarray(field["points"])
        u, v = np.asarray(field["u"]), np.asarray(field["v"])
        speed = np.hypot(u, v)
        # Slack water has no arrow (as on the page), not a dot.
        u, v = np.ma.masked_where(speed == 0, u), np.ma.masked_where(speed == 0, v)
        cell = min(field["spacing"][0], field["spacing"][1] * layers["aspect"])
        quiver = ax.quiver(
            xy[:, 0],
            xy[:, 1],
            u,
            v,
            speed,
            zorder=1,
            scale_units="xy",
            angles="xy",
            width=0.0022,
            headwidth=4,
            cmap=SPEED_COLOURS,
            # The scale's top (over every time of a current that changes in time): lengths
            # compare across pictures of one mission.
            scale=max(float(field["speed_max"]), 1e-12) / (0.85 * cell),
            clim=(field["speed_min"], field["speed_max"] or 1.0),
        )
        bar_ax = fig.add_axes((0.74, 0.79, 0.22, 0.018))
        bar = fig.colorbar(quiver, cax=bar_ax, orientation="horizontal")
        bar.set_label("current speed (m/s)", fontsize=6)
        bar.ax.tick_params(labelsize=5.5)

    else:
        fig.text(0.74, 0.80, f"current: {layers.get('field_note') or 'none'}", fontsize=5.5)

    colours = layers.get("colours") or {}
    land_colour = colours.get("land", "#d9c89b")
    obstacle_colour = colours.get("obstacle", "#8c8c8c")

    def polygon(rings: list[list[list[float]]]) -> Any:
        vertices: list[list[float]] = []
        codes: list[np.uint8] = []
        for ring in rings:
            vertices += [*ring, ring[0]]
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(ring) - 1) + [MplPath.CLOSEPOLY]
        return MplPath(vertices, codes)

    for rings in layers.get("land") or []:
        # Above the sea, under the arrows (none sit on land: their tails may); opaque, as the page.
        ax.add_patch(
            PathPatch(
                polygon(rings), facecolor=land_colour, edgecolor="#a89a6e", lw=0.4, zorder=0.9
            )
        )
    for rings in layers["obstacles"]:
        ax.add_patch(
            PathPatch(
                polygon(rings),
                facecolor=obstacle_colour,
                alpha=0.85,
                edgecolor="#4d4d4d",
                lw=0.6,
                zorder=2,
            )
        )

    handles: list[Any] = []
    vehicle_labels: list[Any] = []
    for r in layers["routes"]:
        xy = np.asarray(r["coordinates"], dtype=float)
        if len(xy) > 1:
            ax.plot(
                xy[:, 0], xy[:, 1], color=r["colour"], lw=1.1, zorder=3, solid_joinstyle="round"
            )
            _route_arrows(ax, xy, r["colour"])
        ax.scatter(
            xy[:1, 0],
            xy[:1, 1],
            marker="s",
            s=22,
            color=r["colour"],
            edgecolor="black",
            lw=0.5,
            zorder=5,
        )
        vehicle_labels.append(
            ax.annotate(
                r["vehicle"],
                xy[0],
                xytext=(4, -4),
                textcoords="offset points",
                fontsize=6,
                fontweight="bold",
                color=r["colour"],
                va="top",
                zorder=6,
                path_effects=_halo(),
            )
        )
        if len(handles) < LEGEND_VEHICLES:
            handles.append(Line2D([], [], color=r["colour"], lw=2, label=_vehicle_label(r)))
    if len(layers["routes"]) > LEGEND_VEHICLES:
        handles.append(
            Line2D(
                [],
                [],
                ls="",
                label=f"... and {len(layers['routes']) - LEGEND_VEHICLES} more vehicles",
            )
        )

    targets = layers["targets"]
    if targets:
        xy = np.asarray([t["position"] for t in targets])
        skipped = np.array([bool(t.get("skipped")) for t in targets])
        ax.scatter(
            xy[~skipped, 0],
            xy[~skipped, 1],
            s=14,
            facecolor="white",
            edgecolor="black",
            lw=0.8,
            zorder=5,
        )
        if skipped.any():
            ax.scatter(
                xy[skipped, 0],
                xy[skipped, 1],
                s=14,
                facecolor="none",
                edgecolor="#777",
                lw=0.8,
                linestyle=(0, (1.5, 1.5)),
                zorder=5,
            )
        _label_targets(
            ax, fig, targets, vehicle_labels, [r["coordinates"][0] for r in layers["routes"]]
        )

    at = layers.get("at")
    if at is not None:
        for p in at["positions"]:
            ax.scatter(
                [p["position"][0]],
                [p["position"][1]],
                s=64,
                color=p["colour"],
                edgecolor="black",
                lw=0.9,
                zorder=7,
            )

    legend = layers["legend"]
    ax.set_title(_title(layers), fontsize=8, loc="left")
    figures = (
        f"{legend['algorithm']} (seed {legend['seed']})\n"
        f"objective {_fmt(legend['objective'], 1)} s "
        f"({_clock(legend['objective'] or 0)})\n"
        f"lower bound {_fmt(legend['lower_bound'], 1)} s (certified)\n"
        f"q = {_fmt(legend['q'], 3)}   paper q = {_fmt(legend['paper_q'], 3)}"
    )
    if legend.get("makespan") is not None:
        figures += f"\nmakespan {_clock(legend['makespan'])}"
    if layers.get("skipped"):
        figures += f"\nskipped {', '.join(layers['skipped'])}"
        if legend.get("prizes_lost"):
            figures += f" (prizes {_fmt(legend['prizes_lost'], 0)} s)"
    fig.text(0.74, 0.93, figures, fontsize=6.5, va="top", linespacing=1.5)
    handles += [
        Line2D(
            [],
            [],
            marker="o",
            ls="",
            markerfacecolor="white",
            markeredgecolor="black",
            markersize=4,
            label="target: id and demands",
        ),
        Line2D(
            [],
            [],
            marker="s",
            ls="",
            color="#888",
            markeredgecolor="black",
            markersize=4,
            label="vehicle start",
        ),
        Patch(facecolor=obstacle_colour, edgecolor="#4d4d4d", label="obstacle"),
    ]
    if layers.get("skipped"):
        handles.insert(
            len(handles) - 2,
            Line2D(
                [],
                [],
                marker="o",
                ls="",
                markerfacecolor="none",
                markeredgecolor="#777",
                markersize=4,
                label="skipped target",
            ),
        )
    if at is not None:
        handles.append(
            Line2D(
                [],
                [],
                marker="o",
                ls="",
                color="#888",
                markeredgecolor="black",
                markersize=5,
                label=f"vehicle at {_when(at['t'], legend.get('start_time'))}",
            )
        )
    if layers.get("land"):
        still = layers.get("land_is") == "still"
        handles.append(
            Patch(
                facecolor=land_colour,
                edgecolor="#a89a6e",
                label="land (dataset)" + (", crossed as still water" if still else ""),
            )
        )
    fig.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.735, 0.70),
        fontsize=5.5,
        frameon=False,
        handlelength=1.6,
        borderaxespad=0,
    )
    out = Path(out)
    fig.savefig(out, dpi=dpi, format="png")
    return out
