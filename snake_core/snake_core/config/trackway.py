"""The trackway of Fig. 6 and S2.1, and the five cases of Section 2.3."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from snake_core.config._load import spec

CaseName = Literal["i", "ii", "iii", "iv", "v"]
CASE_NAMES: tuple[str, ...] = ("i", "ii", "iii", "iv", "v")


@dataclass(frozen=True)
class MainBump:
    """The bump with a cylindrical top; its rear edge is the x origin."""

    length: float = spec(0.49, unit="m", gt=0.0, le=3.0)
    height: float = spec(0.12, unit="m", gt=0.0, le=1.0)

    def check(self) -> list[tuple[str, str, str]]:
        if self.height > self.length / 2:
            return [
                ("height", f"{self.height:g} m", f"<= half the length ({self.length / 2:g} m) for a cylindrical cap")
            ]
        return []


@dataclass(frozen=True)
class ExtraBump:
    """The near half-cylindrical bump of case v, in front of the main bump."""

    length: float = spec(0.25, unit="m", gt=0.0, le=3.0)
    height: float = spec(0.13, unit="m", gt=0.0, le=1.0)
    gap: float = spec(0.29, unit="m", ge=0.0, le=5.0, doc="from the main bump's front edge to this bump's rear edge")


@dataclass(frozen=True)
class Plate:
    """The acrylic plate of case iv, present only while the initial shape is recorded.

    It rests with its front edge on the ground in front of the main bump and leans back on the bump's
    downhill (Fig. 6(b)), so the body laid over it touches a straight ramp instead of the push point
    (docs/twin.md, "Case iv plate").
    """

    length: float = spec(0.3, unit="m", gt=0.0, le=2.0)
    thickness: float = spec(0.006, unit="m", gt=0.0, le=0.05, doc="not given in the paper; 6 mm acrylic sheet assumed")
    start: float = spec(
        0.63,
        unit="m",
        ge=-5.0,
        le=5.0,
        doc="x of the plate's front edge on the ground; it leans back on the main bump's downhill",
    )


@dataclass(frozen=True)
class TerrainConfig:
    """Ground and bumps, all covered in the same rubber sheet."""

    main_bump: MainBump = spec(MainBump())
    extra_bump: ExtraBump = spec(ExtraBump())
    plate: Plate = spec(Plate())
    ground_start: float = spec(-1.5, unit="m", lt=0.0, ge=-10.0, doc="x where the modelled ground begins")
    ground_end: float = spec(2.5, unit="m", gt=0.0, le=20.0, doc="x where the modelled ground ends")


@dataclass(frozen=True)
class CaseConfig:
    """One of the five cases: backward load, plate and extra bump."""

    description: str = spec("")
    backward_load: float = spec(0.0, unit="N", ge=0.0, le=20.0, doc="horizontal force pulling the tail backward")
    plate: bool = spec(False)
    extra_bump: bool = spec(False)


@dataclass(frozen=True)
class CasesConfig:
    """Cases i-v."""

    i: CaseConfig = spec()
    ii: CaseConfig = spec()
    iii: CaseConfig = spec()
    iv: CaseConfig = spec()
    v: CaseConfig = spec()

    def get(self, name: str) -> CaseConfig:
        if name not in CASE_NAMES:
            raise KeyError(f"unknown case {name!r}; cases are {', '.join(CASE_NAMES)}")
        case: CaseConfig = getattr(self, name)
        return case
