"""Compile a well-constrained Model into a solving plan: a short sequence of small steps.

The planner follows the paper's solving paths (§2.6, §3.2, §4, Figs. 7–8): starting from the
ground it repeatedly takes the cheapest step whose inputs are known —

- ``PLACE``   the remaining points of a body whose frame is known (two known points, or one
  known point and a known orientation, as for a prismatic block on its guide);
- ``POLAR``   the point a rotary drive turns about its joint, from the reference ray;
- ``SLIDE``   the point a linear drive moves along its slot or guide;
- ``DYAD``    a joint from two known distances (circle–circle; a linear drive between two pins
  gives one of the distances);
- ``CIRCLE_LINE`` a point on a slot line (or a prismatic block's point on its shifted line) at
  a known distance from a known point;
- ``SLOT_TURN`` a body turning about its one known point so that its slot passes through a known
  pin (the slotted lever of an inverted slider-crank or a quick-return);
- ``LINE_LINE`` a prismatic block's point on its guide where the block's own slot passes through a
  known pin (the yoke of a Scotch yoke): two lines meet;
- ``ROLL``    a wheel's orientation from the wheel it meshes with (or is belted to), by the exact
  rolling relation on unwrapped angles (spec §3); the wheel's points are then placed on it;
- ``EPICYCLIC`` a planet's orientation and its carrier's together, when the planet rolls on two
  wheels of known orientation that share one center the carrier turns about (a sun and a ring):
  the two rolling relations are linear in the two angles, solved exactly;
- ``CLUSTER`` bodies whose angles differ by drive-dependent amounts (drives between them,
  rolling pairs on a body that holds both centers, prismatics: linear relations, eliminated)
  turn as one frame about their known point, and one of its points is a dyad from there
  (``CLUSTER_LINE``: on a known slot's line);
- ``NUMERIC`` when nothing closed-form applies: the smallest set of bodies whose constraints
  determine them together (a class-III triad), solved by damped Newton.

Each closed-form step records from the sketch which of its two solutions it takes (its branch).
The Plan is plain data — enum kinds, integer index tuples and a table of constants computed from
the sketch — so it serialises to JSON and a runtime can execute it without the compiler. The
constants are recomputed per design (:func:`plan_constants`), so one plan serves many designs of
the same topology.

This module is the entry point: :func:`compile_plan`, :func:`plan_constants` and the order in
which the step finders are tried (``_Planner.run``). The plan's data types are
``compiler/steps.py``, the planner's bookkeeping ``compiler/plan_state.py`` (with the work
queues that keep the search linear in the mechanism's size), the closed forms
``compiler/closed_forms.py``, the angles' linear relations ``compiler/angle_clusters.py`` and
the numeric blocks ``compiler/numeric_blocks.py``.
"""

from __future__ import annotations

import contextlib

import numpy as np

from .angle_clusters import AngleClusters
from .closed_forms import ClosedForms
from .declared import Declared, fill_declared
from .model import GROUND, Model
from .numeric_blocks import NumericBlocks
from .plan_state import Geometry
from .steps import SCHEMA_VERSION, Plan, PlanError

# Geometry (plan_state.py) is the input of plan_constants, so its callers find it here
__all__ = ["Geometry", "compile_plan", "plan_constants"]


def compile_plan(model: Model) -> Plan:
    """Plan how to solve ``model`` (which must be well constrained)."""
    planner = _Planner(model)
    planner.run()
    return Plan(SCHEMA_VERSION, model.name, tuple(p.name for p in model.points),
                tuple(b.name for b in model.bodies), tuple(d.name for d in model.drives),
                tuple(d.law for d in model.drives), tuple(planner.steps),
                tuple(float(v) for v in planner.c.values), tuple(planner.c.names),
                tuple(model.bodies[GROUND].points), tuple(planner.ground_consts),
                tuple(b.points for b in model.bodies), model.unit, model.measures)


def plan_constants(plan: Plan, model: Model, geometry: Geometry | None = None,
                   declared: Declared | None = None):
    """The constant table of ``plan`` for another design (same topology) ``model``, or — with
    ``geometry`` — for many designs at once: a (D, n_consts) array. The plan's topology
    decisions are taken from ``model``; only the numbers come from ``geometry``, and with
    ``declared`` (the designs' constructions, compiler/declared.py) the branches their
    constructions name and the lengths they declare where a design's sketch has none."""
    again = _Planner(model, geometry)
    # designs marked not valid (NaN or huge sketches) give NaN constants here: the runtime
    # skips them, so numpy's warnings about them would only leak internal paths
    with np.errstate(all="ignore") if geometry is not None else contextlib.nullcontext():
        again.run()
    # the same steps on the same points: a design whose sketch made the planner orient a body
    # by other points would give constants that this plan's steps read wrongly
    if [(s.kind, s.solves, s.points, s.consts) for s in again.steps] != \
            [(s.kind, s.solves, s.points, s.consts) for s in plan.steps] or \
            len(again.c.values) != len(plan.constants):
        raise PlanError("the design does not have the plan's topology")
    if geometry is None:
        return again.c.values
    D = geometry.xy.shape[0]
    table = np.empty((D, len(again.c.values)))
    for k, v in enumerate(again.c.values):
        table[:, k] = v
    if declared is not None:
        fill_declared(plan, table, geometry.xy, declared)
    return table


class _Planner(ClosedForms, AngleClusters, NumericBlocks):
    """The greedy search: closed-form steps in a fixed order, a numeric block when none applies."""

    def run(self) -> None:
        m = self.m
        n = len(m.points)
        guard = 0
        while len(self.known) < n:
            guard += 1
            if guard > 4 * n + 10:
                raise PlanError("the planner made no progress")
            candidates, self.touched = sorted(self.touched), set()
            placed = [b for b in candidates if self.place(b)]
            if placed:
                continue
            agenda = self.agenda
            if agenda.drives.first(lambda k: self.polar(k) or self.slide(k)):
                continue
            if any(self.roll(k) for k in range(len(m.pairs))):
                continue
            if any(self.epicyclic(w) for w in range(len(m.wheels))):
                continue
            if agenda.points.first(self.dyad):  # (each says no about a known point)
                continue
            if agenda.on_line.first(self.circle_line):
                continue
            if any(self.slot_turn(k) for k in range(len(m.slots))):
                continue
            if any(self.line_line(k) for k in range(len(m.slots))):
                continue
            if self.cluster():  # the angles' linear relations eliminated, before any block
                continue
            self.numeric()
        while any(self.roll(k) for k in range(len(m.pairs))):
            pass  # the angles of wheels that carry nothing, for the result's wheel_angles
