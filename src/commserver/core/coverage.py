"""Coverage: the mean received power, and the delivery probability under the reception
rule, that one transmitter would give a receiver at each cell of a grid (the panel's
heat map, ``/api/coverage``).

Pure: the link's effective parameter values in, a grid out.  The mean is the path-loss
model's (``radio.pathloss.loss_db``), so shadowing is excluded (its mean in dB is 0),
and the probability is the reception rule's alone (``radio.reception``): not the
thesis's range or delivery probability, nor obstructions, which are per link and
listed beside the grid rather than folded into it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from commserver.core.params import Value
from commserver.core.radio.pathloss import loss_db
from commserver.core.radio.reception import ber_qpsk, logistic
from commserver.core.system import CommSystem
from commserver.exceptions import InvalidArgumentError, UnknownRobotError
from commserver.quoting import quote

MAX_CELLS = 200  # columns or rows at most (40,000 cells: a few ms to compute)


@dataclass(frozen=True, slots=True)
class Area:
    """The rectangle a grid covers, and how finely: ``cols`` x ``rows`` cells."""

    x0: float
    y0: float
    x1: float
    y1: float
    cols: int
    rows: int

    def centre(self, col: int, row: int) -> tuple[float, float]:
        """The centre of cell (col, row); row 0 is the bottom (the lowest y)."""
        return (
            self.x0 + (col + 0.5) * (self.x1 - self.x0) / self.cols,
            self.y0 + (row + 0.5) * (self.y1 - self.y0) / self.rows,
        )


def check_area(x0: float, y0: float, x1: float, y1: float, cols: int, rows: int) -> Area:
    """The area, or an InvalidArgumentError naming what is wrong with it."""
    for name, value in (("x0", x0), ("y0", y0), ("x1", x1), ("y1", y1)):
        if not math.isfinite(value):
            raise InvalidArgumentError(name, f"must be a finite number, not {quote(value)}")
    if not (x1 > x0 and y1 > y0):
        raise InvalidArgumentError("x1", "the area must have x1 > x0 and y1 > y0")
    for name, count in (("cols", cols), ("rows", rows)):
        if not 1 <= count <= MAX_CELLS:
            raise InvalidArgumentError(name, f"must be 1 to {MAX_CELLS}, not {count}")
    return Area(x0, y0, x1, y1, cols, rows)


def mean_rx_power(values: Mapping[str, Value], distance: float) -> float:
    """tx power - PL(d): the received power without shadowing or obstruction."""
    return float(values["path_loss.tx_power_dbm"]) - loss_db(values, distance)  # type: ignore[arg-type]


def delivery_probability(values: Mapping[str, Value], rx_dbm: float, payload_bytes: int) -> float:
    """The reception rule's probability of taking a copy received at ``rx_dbm``."""
    kind = values["reception.kind"]
    if kind == "threshold":
        return 1.0 if rx_dbm >= float(values["reception.sensitivity_dbm"]) else 0.0  # type: ignore[arg-type]
    if kind == "logistic":
        midpoint = float(values["reception.midpoint_dbm"])  # type: ignore[arg-type]
        return logistic(rx_dbm, midpoint, float(values["reception.width_db"]))  # type: ignore[arg-type]
    snr = rx_dbm - float(values["reception.noise_floor_dbm"])  # type: ignore[arg-type]
    return float((1.0 - ber_qpsk(snr)) ** payload_bytes)


def coverage(
    values: Mapping[str, Value],
    origin: tuple[float, float],
    area: Area,
    payload_bytes: int = 16,
) -> dict[str, object]:
    """Per cell (rows bottom to top, each left to right): mean rx power in dBm and the
    delivery probability, for a transmitter at ``origin`` with the link ``values``."""
    if values["path_loss.kind"] == "off":
        raise InvalidArgumentError(
            "path_loss", "path_loss.kind is off: there is no received power to map"
        )
    power: list[list[float]] = []
    probability: list[list[float]] = []
    for row in range(area.rows):
        power_row, probability_row = [], []
        for col in range(area.cols):
            x, y = area.centre(col, row)
            rx = mean_rx_power(values, math.hypot(x - origin[0], y - origin[1]))
            power_row.append(round(rx, 3))
            probability_row.append(round(delivery_probability(values, rx, payload_bytes), 6))
        power.append(power_row)
        probability.append(probability_row)
    return {
        "area": [area.x0, area.y0, area.x1, area.y1],
        "cols": area.cols,
        "rows": area.rows,
        "origin": list(origin),
        "rx_power_dbm": power,
        "delivery_prob": probability,
        "path_loss": values["path_loss.kind"],
        "reception": values["reception.kind"],
        "payload_bytes": payload_bytes,
    }


NO_RECEIVER = "\x00coverage"  # no robot's name: the receiver scope of a grid cell is empty


def default_area(system: CommSystem, cols: int, rows: int) -> Area:
    """Every placed robot's bounding box with a 10 % margin (at least 10 units a side)."""
    points = [p for r in system.records() if (p := system.geometry.position(r.name)) is not None]
    xs, ys = [p[0] for p in points] or [0.0], [p[1] for p in points] or [0.0]
    width, height = max(max(xs) - min(xs), 10.0), max(max(ys) - min(ys), 10.0)
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    return check_area(
        cx - 0.6 * width, cy - 0.6 * height, cx + 0.6 * width, cy + 0.6 * height, cols, rows
    )


def of_transmitter(
    system: CommSystem, name: str, area: Area | None, payload_bytes: int, cols: int, rows: int
) -> dict[str, object]:
    """The grid of robot ``name`` as a transmitter, at its position, with its own (robot
    and system scope) parameters; and the obstructions the environment pushed on its
    links, with their receivers' positions, to draw beside it."""
    if not system.is_robot_exist(name):
        raise UnknownRobotError(f"no robot named {quote(name)}")
    where = system.geometry.position(name)
    if where is None:
        raise InvalidArgumentError("robot", f"{quote(name)} has no position yet")
    values = system.radio.params.effective(name, NO_RECEIVER)
    grid = coverage(
        values, (where[0], where[1]), area or default_area(system, cols, rows), payload_bytes
    )
    obstructions = []
    for (sender, receiver), what in sorted(system.radio.obstructions.links.items()):
        if sender == name:
            at = system.geometry.position(receiver)
            obstructions.append(
                {
                    "receiver": receiver,
                    "blocked": what.blocked,
                    "extra_loss_db": what.extra_loss_db,
                    "position": None if at is None else [at[0], at[1]],
                }
            )
    grid.update(robot=name, obstructions=obstructions)
    return grid
