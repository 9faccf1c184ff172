"""The task objects as MJCF fragments: bowls, plates, a spring button, a scale, a basket and a mango.

Primitives only. Where a round object needs to sit or be grasped stably, its collision shape is a box (box-box
contacts give a flat, multi-point support in MuJoCo) and a cylinder or ellipsoid is drawn over it (visual geoms,
no contacts; the collision shapes sit in geom group 3, which cameras do not draw). Two objects of one kind are
visually identical, which is what makes the repetition tasks aliased.

Fixtures (plates, button, scale, basket) are bodies welded to the table that a reset moves by setting their
`body_pos`; movables (bowls, mango) have a free joint that a reset sets in `qpos`. Heights are above the table top.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.scene import SceneParts

# Plate: a round plate drawn over a thin square support.
PLATE_RADIUS = 0.065
PLATE_TOP = 0.008
# Bowl: 6 cm across, 4.5 cm tall; grasped across two faces of its square core.
BOWL_HALF = 0.028  # half the core's width (m): the fingers close to this
BOWL_HALF_HEIGHT = 0.0225
BOWL_MASS = 0.12
# Button: a 7 cm base with a 3.6 cm cap on a sprung slide (preloaded against its top stop, so it always comes back
# to the same pose).
BUTTON_BASE_TOP = 0.04
BUTTON_CAP_HALF_HEIGHT = 0.01
BUTTON_TRAVEL = 0.015
BUTTON_STIFFNESS = 300.0  # N/m
BUTTON_PRELOAD = 0.004  # m of spring compression at the top stop
# Scale: a platform on a stiff spring; the reading is the platform's deflection times stiffness over g.
SCALE_BASE_TOP = 0.03
SCALE_PLATFORM_HALF_HEIGHT = 0.005
SCALE_STIFFNESS = 3000.0  # N/m
# Basket: 14 cm square inside, 5 cm walls.
BASKET_HALF = 0.07
BASKET_WALL_HEIGHT = 0.05
# Mango: an ellipsoid drawn over a box core, grasped across its 5.4 cm width.
MANGO_HALF = (0.040, 0.027, 0.027)
MANGO_MASS = 0.15

ASSETS = """
    <material name="plate" rgba="0.93 0.93 0.9 1"/>
    <material name="bowl" rgba="0.25 0.45 0.75 1"/>
    <material name="bowl_inside" rgba="0.15 0.28 0.5 1"/>
    <material name="button_base" rgba="0.3 0.3 0.32 1"/>
    <material name="button_cap" rgba="0.85 0.15 0.12 1"/>
    <material name="scale" rgba="0.75 0.77 0.8 1"/>
    <material name="scale_top" rgba="0.55 0.57 0.6 1"/>
    <material name="basket" rgba="0.55 0.38 0.2 1"/>
    <material name="mango" rgba="0.95 0.65 0.1 1"/>
"""

# Visual-only geoms: drawn, never in contact, massless.
_VISUAL = 'contype="0" conaffinity="0" group="1" density="0"'


@dataclass(frozen=True)
class ObjectXml:
    """One object's fragments; `movable` says whether it has a free joint (else it is a fixture)."""

    name: str
    kind: str
    movable: bool
    worldbody: str
    contact: str = ""


def plate(name: str) -> ObjectXml:
    body = f"""
    <body name="{name}" pos="0.45 -0.2 0">
      <geom name="{name}_support" type="box" size="0.05 0.05 {PLATE_TOP / 2}" pos="0 0 {PLATE_TOP / 2}"
            group="3"/>
      <geom name="{name}_visual" type="cylinder" size="{PLATE_RADIUS} {PLATE_TOP / 2}" pos="0 0 {PLATE_TOP / 2}"
            material="plate" {_VISUAL}/>
    </body>"""
    return ObjectXml(name, "plate", False, body)


def bowl(name: str) -> ObjectXml:
    h, w = BOWL_HALF_HEIGHT, BOWL_HALF
    body = f"""
    <body name="{name}" pos="0.45 -0.2 {PLATE_TOP + h}">
      <freejoint name="{name}"/>
      <geom name="{name}_core" type="box" size="{w} {w} {h}" mass="{BOWL_MASS}" group="3"
            friction="1 0.01 0.001"/>
      <geom name="{name}_wall" type="cylinder" size="{w + 0.002} {h}" material="bowl" {_VISUAL}/>
      <geom name="{name}_rim" type="cylinder" size="{w + 0.005} 0.003" pos="0 0 {h - 0.003}" material="bowl"
            {_VISUAL}/>
      <geom name="{name}_inside" type="cylinder" size="{w - 0.003} 0.001" pos="0 0 {h + 0.0005}"
            material="bowl_inside" {_VISUAL}/>
    </body>"""
    return ObjectXml(name, "bowl", True, body)


def button(name: str) -> ObjectXml:
    top, hh = BUTTON_BASE_TOP, BUTTON_CAP_HALF_HEIGHT
    body = f"""
    <body name="{name}" pos="0.45 0.0 0">
      <geom name="{name}_base" type="box" size="0.035 0.035 {top / 2}" pos="0 0 {top / 2}" material="button_base"/>
      <body name="{name}_cap" pos="0 0 {top + hh}">
        <joint name="{name}_press" type="slide" axis="0 0 1" range="-{BUTTON_TRAVEL} 0"
               stiffness="{BUTTON_STIFFNESS}" springref="{BUTTON_PRELOAD}" damping="3"/>
        <geom name="{name}_cap" type="box" size="0.018 0.018 {hh}" mass="0.03" group="3"/>
        <geom name="{name}_cap_visual" type="cylinder" size="0.02 {hh}" material="button_cap" {_VISUAL}/>
      </body>
    </body>"""
    return ObjectXml(name, "button", False, body, f'<exclude body1="{name}" body2="{name}_cap"/>')


def scale(name: str) -> ObjectXml:
    top, hh = SCALE_BASE_TOP, SCALE_PLATFORM_HALF_HEIGHT
    body = f"""
    <body name="{name}" pos="0.45 -0.1 0">
      <geom name="{name}_base" type="box" size="0.06 0.06 {top / 2}" pos="0 0 {top / 2}" material="scale"/>
      <body name="{name}_platform" pos="0 0 {top + hh}">
        <joint name="{name}_platform" type="slide" axis="0 0 1" range="-0.01 0.01" stiffness="{SCALE_STIFFNESS}"
               damping="40"/>
        <geom name="{name}_platform" type="box" size="0.055 0.055 {hh}" mass="0.2" material="scale_top"/>
      </body>
    </body>"""
    return ObjectXml(name, "scale", False, body, f'<exclude body1="{name}" body2="{name}_platform"/>')


def basket(name: str) -> ObjectXml:
    a, h, t = BASKET_HALF, BASKET_WALL_HEIGHT / 2, 0.004
    walls = "".join(
        f'\n      <geom name="{name}_wall{i}" type="box" size="{sx} {sy} {h}" pos="{px} {py} {h}" material="basket"/>'
        for i, (sx, sy, px, py) in enumerate(
            [(a + t, t, 0, a + t), (a + t, t, 0, -a - t), (t, a, a + t, 0), (t, a, -a - t, 0)]
        )
    )
    body = f"""
    <body name="{name}" pos="0.45 -0.3 0">
      <geom name="{name}_floor" type="box" size="{a} {a} 0.003" pos="0 0 0.003" material="basket"/>{walls}
    </body>"""
    return ObjectXml(name, "basket", False, body)


def mango(name: str) -> ObjectXml:
    hx, hy, hz = MANGO_HALF
    body = f"""
    <body name="{name}" pos="0.45 0.05 {hz}">
      <freejoint name="{name}"/>
      <geom name="{name}_core" type="box" size="{hx} {hy} {hz}" mass="{MANGO_MASS}" group="3"
            friction="1 0.01 0.001"/>
      <geom name="{name}_visual" type="ellipsoid" size="{hx + 0.005} {hy + 0.003} {hz + 0.002}" material="mango"
            {_VISUAL}/>
    </body>"""
    return ObjectXml(name, "mango", True, body)


def scene_parts(objects: tuple[ObjectXml, ...]) -> SceneParts:
    """The fragments of all `objects` as the twin's SceneParts (shared materials once)."""
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise ValueError(f"object names must be unique, got {names}")
    return SceneParts(
        worldbody="".join(o.worldbody for o in objects),
        assets=ASSETS,
        contact="".join(o.contact for o in objects),
    )
