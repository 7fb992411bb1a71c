"""Table I's five columns as named presets: which controller blocks each switches on, the
gait it tracks and why (see the package's docstring for the table)."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..control.paper import PaperConfig
from ..errors import ParameterError

SCENARIOS = (1, 2, 3, 4, 5)


@dataclass(frozen=True)
class Scenario:
    """One column of Table I: the blocks, the tracked gait and why."""

    number: int
    feature: str
    config: PaperConfig | None  # None: the open-loop replay
    gait_family: str
    gait_speed_cm_s: float
    why: str
    table: dict[str, str] = field(default_factory=dict)

    @property
    def open_loop(self) -> bool:
        return self.config is None


_BASE = PaperConfig()  # scenario 4: linear, stance fwd+fb, flight fb, modifier, Raibert, arc
_FF_ONLY = PaperConfig(interpolation="spline", ff_stance=True, ff_flight=True, fb_stance=False,
                       fb_flight=False, modifier=False, raibert=False, arc=False)
_STD = "the flat-ground energy optimum at the paper's nominal speed (open-loop unstable)"

PRESETS: dict[int, Scenario] = {
    1: Scenario(1, "open loop", None, "standard", 14.5, _STD, {
        "interpolation": "-", "stance": "-", "flight": "-", "soft transitions": "-",
        "Raibert": "no", "arc": "no", "regulator": "no"}),
    2: Scenario(2, "pure feed-forward", _FF_ONLY, "standard", 14.5, _STD, {
        "interpolation": "spline", "stance": "fwd", "flight": "fwd", "soft transitions": "no",
        "Raibert": "no", "arc": "no", "regulator": "no"}),
    3: Scenario(3, "+ feedback", _FF_ONLY.replace(fb_stance=True, fb_flight=True), "standard",
                14.5, _STD, {
        "interpolation": "spline", "stance": "fwd + fb", "flight": "fwd + fb",
        "soft transitions": "no", "Raibert": "no", "arc": "no", "regulator": "no"}),
    4: Scenario(4, "+ trajectory modifier", _BASE, "clear8cm", 3.2,
                "Table I runs it at about 3.2 cm/s and onto rough ground of sigma 4.06 cm: "
                "the 8.12 cm foot clearance is 2 sigma", {
        "interpolation": "linear", "stance": "fwd + fb", "flight": "fb",
        "soft transitions": "yes", "Raibert": "yes", "arc": "yes", "regulator": "no"}),
    5: Scenario(5, "+ regulator", _BASE.replace(regulator=True), "clear4cm", 14.5,
                "the paper's scenario-5 speed; 4.06 cm clearance is 1.75 sigma of its rough "
                "ground (sigma 2.32 cm)", {
        "interpolation": "linear", "stance": "fwd + fb", "flight": "fb",
        "soft transitions": "yes", "Raibert": "yes", "arc": "yes", "regulator": "yes"}),
}


def scenario(n: int) -> Scenario:
    """The preset of Table I's scenario n (1..5)."""
    if n not in PRESETS:
        raise ParameterError("scenario", n, f"must be one of {list(SCENARIOS)}")
    return PRESETS[n]
