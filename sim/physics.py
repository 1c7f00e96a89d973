"""Physics settings of the simulator and their named presets (``namo-bt sim/run --physics``).

Kept apart from ``world.py`` so that the command line can offer the preset names without importing PyBullet.
``tools/bench_physics.py`` compares every setting with a converged reference (dt 2.5 ms, 100 iterations).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PhysicsSettings:
    """Fixed integration settings (changing them changes results: compare runs only at equal settings).

    Known limit of these defaults: at dt 10 ms with PyBullet's default contact ERP a pushed box sinks about
    5 mm into the floor, so a pushed cluster can jam for seconds at the 0.5 mm rim of a friction tile where
    the reference slides on. The ``faithful`` preset (contact ERP 0.4, boxes in maximal coordinates) removes
    that and is cheaper; it is not the default because the push executor's figures (missions, Fig. 8,
    Table II) were measured and tuned on these settings, and two missions need replans under it (README).
    """

    dt: float = 1.0 / 100.0      # 2 physics steps per 50 Hz control period
    solver_iterations: int = 20
    non_contact_iterations: int = 1      # inner solver passes over joints and motors per iteration
    contact_erp: float | None = None     # None: PyBullet's own default
    maximal_coordinate_boxes: bool = False  # True: boxes as rigid bodies instead of one-body multibodies


DEFAULT_PHYSICS = PhysicsSettings()

#: Named settings. ``faithful`` is the cheapest setting measured close to the converged reference: pushed
#: boxes sink under 1 mm instead of ~5 mm and slide over friction-tile rims, at ~88 % of the default's cost.
PHYSICS_PRESETS: dict[str, PhysicsSettings] = {
    "default": DEFAULT_PHYSICS,
    "faithful": PhysicsSettings(contact_erp=0.4, maximal_coordinate_boxes=True),
}


def physics_preset(name: str) -> PhysicsSettings:
    """The settings of a named preset; ValueError naming the choices for an unknown one."""
    try:
        return PHYSICS_PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown physics preset {name!r} (expected one of {', '.join(PHYSICS_PRESETS)})") from None


def preset_name(settings: PhysicsSettings) -> str:
    """The preset's name of ``settings``, or ``custom``."""
    return next((name for name, s in PHYSICS_PRESETS.items() if s == settings), "custom")
