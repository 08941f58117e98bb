"""The tables of a scenario file, as pydantic models (types and shapes only).

Values the model itself checks (a negative delay, a probability over 100, a name with
a space) are left to the core: ``scenario.load`` runs every setting and timeline
entry through the control op table on a scratch model before anything starts.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    StrictBool,
    StrictInt,
    StrictStr,
    model_validator,
)

Number = Annotated[float, Strict()]  # an int or a float, never a string or a bool


class Table(BaseModel):
    """Every table refuses keys it does not know (a typo is an error, not a no-op)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Meta(Table):
    """[scenario]: a name, a description, and the defaults of ``commserver run``."""

    name: StrictStr = ""
    description: StrictStr = ""
    seed: StrictInt = 0
    ticks: StrictInt = Field(100, ge=1)


class System(Table):
    """[system]: the system parameters (User Manual table 4)."""

    range: Number | None = None
    delay: StrictInt | None = None
    delivery_prob: Number | None = None
    link_enabled: StrictBool = True


class Robot(Table):
    """[robots.NAME]: a robot's settings, applied before it connects."""

    comm_type: StrictInt = 7
    range: Number | None = None
    send_link: StrictBool = True
    receive_link: StrictBool = True
    groups: list[StrictStr] = []


class Fleet(Table):
    """[fleet]: ``count`` robots named PREFIX0..PREFIX(count-1), zero-padded."""

    count: StrictInt = Field(0, ge=0)
    prefix: StrictStr = "r"
    comm_type: StrictInt = 7


class Pair(Table):
    """[[pairs]]: the parameters of one robot pair, both ways (User Manual table 5)."""

    robot1: StrictStr
    robot2: StrictStr
    delay: StrictInt | None = None
    delivery_prob: Number | None = None


class At(Table):
    """[[at]]: run control op ``op`` with ``args`` at ``tick``, then every ``every``
    ticks up to and including ``until``."""

    tick: StrictInt = Field(ge=0)
    op: StrictStr
    args: dict[StrictStr, Any] = {}
    every: StrictInt | None = Field(None, ge=1)
    until: StrictInt | None = None

    @model_validator(mode="after")
    def _repeat(self) -> At:
        if self.until is not None and self.every is None:
            raise ValueError("'until' needs 'every'")
        if self.until is not None and self.until < self.tick:
            raise ValueError(f"'until' ({self.until}) is before 'tick' ({self.tick})")
        return self


class Motion(Table):
    """[motion]: where robots are in ``commserver run`` (serve takes the environment's)."""

    model: Literal["random_waypoint", "static", "trajectories"] = "random_waypoint"
    box: list[Number] = Field([100.0, 100.0], min_length=2, max_length=3)
    speed: list[Number] = Field([0.5, 1.5], min_length=2, max_length=2)
    pause: StrictInt = Field(0, ge=0)
    file: StrictStr | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Motion:
        if (self.model == "trajectories") != (self.file is not None):
            raise ValueError("model 'trajectories' and 'file' go together")
        if any(side <= 0 for side in self.box):
            raise ValueError("every side of 'box' must be > 0")
        if not 0 <= self.speed[0] <= self.speed[1]:
            raise ValueError("'speed' is [min, max] with 0 <= min <= max")
        return self


class Traffic(Table):
    """[[traffic]]: what robots send in ``commserver run``, every ``every`` ticks."""

    pattern: Literal["broadcast", "p2p", "group"]
    senders: list[StrictStr] | Literal["*"] = "*"
    to: StrictStr | None = None
    group: StrictStr | None = None
    every: StrictInt = Field(1, ge=1)
    start: StrictInt = Field(1, ge=1)
    size: StrictInt = Field(16, ge=0, le=1 << 20)

    @model_validator(mode="after")
    def _address(self) -> Traffic:
        if (self.pattern == "p2p") != (self.to is not None):
            raise ValueError("pattern 'p2p' and 'to' go together")
        if (self.pattern == "group") != (self.group is not None):
            raise ValueError("pattern 'group' and 'group' go together")
        return self


class ScenarioFile(Table):
    """A whole scenario file."""

    scenario: Meta = Meta()
    system: System = System()
    radio: dict[StrictStr, Any] = {}
    fleet: Fleet = Fleet()
    robots: dict[StrictStr, Robot] = {}
    pairs: list[Pair] = []
    groups: dict[StrictStr, list[StrictStr]] = {}
    at: list[At] = []
    motion: Motion = Motion()
    traffic: list[Traffic] = []
