"""The difference of two project specs as edits of the running application.

:func:`plan_edit` compares the spec an application runs with an edited one and lists the
application's edits (:mod:`studio.engine.edits`) that make it run the edited one:

1. renames (nothing is rebuilt for them);
2. removals, the users first (CCs, VKCs, frames, bodies); a body whose model changed is
   removed and added again, and so are the frames on it and the VKCs and CCs on those;
3. bodies: moved bases (``set_body_pose``), known motions, new bodies (their models are
   loaded by :func:`plan_edit`, before the application is touched);
4. frames, VKCs and CCs added or replaced; the solver; the estimation; the rate.

:meth:`SpecEdit.apply` runs the edits between two ticks; when one fails, those done are
undone in reverse order, so a refused edit leaves the application as it was.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.application import Application, ConfigurationError
from studio.project.build import (
    add_body,
    cc_args,
    expanded_tasks,
    frame_args,
    load_body,
    motion_of,
    set_control_law,
    solver_args,
    uncertainty_of,
    vkc_args,
)
from studio.project.cross_checks import raise_for_spec
from studio.project.errors import ProjectError
from studio.project.renames import Renames
from studio.project.schema import (
    CCSpec,
    ObjectFrameSpec,
    ObjectSpec,
    ProjectSpec,
    RobotSpec,
    SolverSpec,
    VKCSpec,
)
from studio.scene.objects import SceneObject
from studio.scene.robot import Robot
from studio.spatial import pose_from_xyz_rpy
from studio.tasks.vkc import LoopClosureError

Edit = Callable[[Application], None]


@dataclass(frozen=True)
class Step:
    """One edit of the application and the edit that takes it back."""

    what: str
    do: Edit
    undo: Edit


#: A spec's VKCs and CCs with its task packages expanded (:func:`expanded_tasks`).
Expanded = tuple[list[VKCSpec], list[CCSpec]]


@dataclass
class SpecEdit:
    """The edits that take an application from one spec to another (see the module), and
    the new spec's expanded VKCs and CCs (the old ones of the next edit)."""

    steps: list[Step] = field(default_factory=list)
    expanded: Expanded = field(default_factory=lambda: ([], []))

    def add(self, what: str, do: Edit, undo: Edit) -> None:
        self.steps.append(Step(what, do, undo))

    def apply(self, app: Application) -> None:
        """Run every edit; if one fails, undo those done and raise :class:`ProjectError`."""
        done: list[Step] = []
        try:
            for step in self.steps:
                step.do(app)
                done.append(step)
        except (ConfigurationError, LoopClosureError, ValueError) as error:
            for step in reversed(done):
                step.undo(app)
            raise ProjectError(str(error)) from error

    def undo(self, app: Application) -> None:
        """Take every edit back, last first."""
        for step in reversed(self.steps):
            step.undo(app)


def _call(method: str, *args: Any) -> Edit:
    """The edit ``app.method(*args)``."""
    def do(app: Application) -> None:
        getattr(app, method)(*args)
    return do


def _bodies_of(spec: ProjectSpec) -> list[RobotSpec | ObjectSpec]:
    return [*spec.robots, *spec.objects]


def _by_name(items: Sequence[Any]) -> dict[str, Any]:
    return {item.name: item for item in items}


def _add_vkc(spec: VKCSpec) -> Edit:
    def do(app: Application) -> None:
        a = vkc_args(spec)
        app.add_virtual_kinematic_chain(a.name, a.o1, a.o2, a.chain, initial=a.initial,
                                        **a.parameters)
    return do


def _replace_vkc(spec: VKCSpec) -> Edit:
    def do(app: Application) -> None:
        a = vkc_args(spec)
        app.replace_virtual_kinematic_chain(a.name, a.o1, a.o2, a.chain, initial=a.initial,
                                            **a.parameters)
    return do


def _add_cc(spec: CCSpec) -> Edit:
    def do(app: Application) -> None:
        app.add_constraint_controller(**cc_args(app, spec))
        set_control_law(app, spec)
    return do


def _replace_cc(spec: CCSpec, keep_trajectory: bool) -> Edit:
    def do(app: Application) -> None:
        app.replace_constraint_controller(keep_trajectory=keep_trajectory,
                                          **cc_args(app, spec))
        set_control_law(app, spec)
    return do


def _add_frame(spec: ObjectFrameSpec) -> Edit:
    return lambda app: app.add_object_frame(*frame_args(spec))


def _replace_frame(spec: ObjectFrameSpec) -> Edit:
    return lambda app: app.replace_object_frame(*frame_args(spec))


def _add_body(spec: RobotSpec | ObjectSpec, body: Robot | SceneObject | None) -> Edit:
    return lambda app: add_body(app, spec, body)


def _place(spec: RobotSpec | ObjectSpec) -> Edit:
    T = pose_from_xyz_rpy(spec.base.xyz, spec.base.rpy)
    return lambda app: app.set_body_pose(spec.name, T)


def _estimation(spec: ProjectSpec) -> Edit:
    uncertainty: dict[str, Any] = {}
    sensors: list[tuple[str, str, dict[str, Any]]] = []
    for body in _bodies_of(spec):
        if body.uncertainty is not None:
            coordinates, body_sensors = uncertainty_of(body.name, body.uncertainty)
            uncertainty[body.name] = coordinates
            sensors += body_sensors
    return lambda app: app.set_estimation(uncertainty, sensors)


def _no_estimation(app: Application) -> None:
    app.set_estimation({}, [])


def _solver(spec: SolverSpec) -> Edit:
    return lambda app: app.replace_solver(**solver_args(spec))


def _rename(kind: str, old: str, new: str) -> tuple[Edit, Edit]:
    method = {"robots": "rename_body", "objects": "rename_body",
              "object_frames": "rename_object_frame",
              "vkcs": "rename_virtual_kinematic_chain",
              "tasks": "rename_constraint_controller"}[kind]
    return _call(method, old, new), _call(method, new, old)


@dataclass
class _Diff:
    """Which elements of one kind went, came, changed or stay (by name)."""

    old: dict[str, Any]
    new: dict[str, Any]
    readd: set[str] = field(default_factory=set)

    @property
    def gone(self) -> list[str]:
        return [n for n in self.old if n not in self.new or n in self.readd]

    @property
    def came(self) -> list[str]:
        return [n for n in self.new if n not in self.old or n in self.readd]

    @property
    def changed(self) -> list[str]:
        return [n for n in self.new
                if n in self.old and n not in self.readd and self.old[n] != self.new[n]]


def plan_edit(
    old: ProjectSpec, new: ProjectSpec, project_dir: Path | None,
    renames: Renames | None = None, *, check: bool = True,
    old_expanded: Expanded | None = None, keep_trajectories: bool = True,
) -> SpecEdit:
    """The edits that make an application of ``old`` run ``new`` (``renames``: elements
    of ``old`` that ``new`` only renamed). ``check`` runs the cross-reference checks of
    ``new`` first. The models of new bodies are loaded here.

    ``old_expanded``: ``old``'s VKCs and CCs as they were expanded when it was applied (a
    task package on disk may have changed since: an update). ``keep_trajectories``: a CC
    whose spec changed but not its ``trajectory:`` keeps its running generator and clock
    (a skill may have started its own); otherwise it starts its trajectory anew.

    Raises:
        ProjectValidationError: ``new`` fails the cross-reference checks.
        ProjectError: a task package or a body's model cannot be read.
        ConfigurationError: an element's arguments are invalid.
    """
    if check:
        raise_for_spec(new, project_dir)
    renames = renames or Renames()
    before = renames.spec_renamed(old)
    plan = SpecEdit()
    for kind in ("robots", "objects", "object_frames", "vkcs", "tasks"):
        for was, now in getattr(renames, kind).items():
            do, undo = _rename(kind, was, now)
            plan.add(f"rename {was} to {now}", do, undo)
    if old_expanded is None:
        old_vkcs, old_ccs = expanded_tasks(before, project_dir)
    else:
        old_vkcs = [renames.vkc_renamed(v) for v in old_expanded[0]]
        old_ccs = [renames.cc_renamed(c) for c in old_expanded[1]]
    new_vkcs, new_ccs = expanded_tasks(new, project_dir)
    plan.expanded = (new_vkcs, new_ccs)
    bodies = _Diff(_by_name([*before.robots, *before.objects]),
                   _by_name([*new.robots, *new.objects]))
    frames = _Diff(_by_name(before.object_frames), _by_name(new.object_frames))
    vkcs = _Diff(_by_name(old_vkcs), _by_name(new_vkcs))
    ccs = _Diff(_by_name(old_ccs), _by_name(new_ccs))
    _cascade(bodies, frames, vkcs, ccs)
    estimation_changed = _estimation_parts(before) != _estimation_parts(new) or any(
        bodies.new[n].uncertainty is not None for n in bodies.readd)
    if estimation_changed:  # off while bodies and frames change, on again at the end
        plan.add("estimation off", _no_estimation, _estimation(before))
    _removals(plan, bodies, frames, vkcs, ccs)
    _bodies(plan, bodies, project_dir)
    for name in frames.came:
        plan.add(f"add frame {name}", _add_frame(frames.new[name]),
                 _call("remove_object_frame", name))
    for name in frames.changed:
        plan.add(f"replace frame {name}", _replace_frame(frames.new[name]),
                 _replace_frame(frames.old[name]))
    for name in vkcs.came:
        plan.add(f"add VKC {name}", _add_vkc(vkcs.new[name]),
                 _call("remove_virtual_kinematic_chain", name))
    for name in vkcs.changed:
        plan.add(f"replace VKC {name}", _replace_vkc(vkcs.new[name]),
                 _replace_vkc(vkcs.old[name]))
    for name in ccs.came:
        plan.add(f"add CC {name}", _add_cc(ccs.new[name]),
                 _call("remove_constraint_controller", name))
    for name in ccs.changed:
        keep = keep_trajectories and ccs.old[name].trajectory == ccs.new[name].trajectory
        plan.add(f"replace CC {name}", _replace_cc(ccs.new[name], keep),
                 _replace_cc(ccs.old[name], True))
    if before.solver != new.solver:
        plan.add("replace the solver", _solver(new.solver), _solver(before.solver))
    if estimation_changed:
        plan.add("estimation", _estimation(new), _no_estimation)
    _refuse_driver_changes(before, new)
    if before.collisions != new.collisions:
        raise ProjectError("collision pairs change with a reset, not while the application "
                           "runs (POST /api/run/reset after saving)")
    if before.rate_hz != new.rate_hz:
        plan.add("rate", _call("set_rate_hz", new.rate_hz),
                 _call("set_rate_hz", before.rate_hz))
    return plan


def _refuse_driver_changes(before: ProjectSpec, new: ProjectSpec) -> None:
    """A robot's driver is made when the application is built: changing it takes a reset."""
    old_drivers = {r.name: r.driver for r in before.robots}
    redriven = [r.name for r in new.robots if old_drivers.get(r.name, r.driver) != r.driver]
    if redriven:
        raise ProjectError(f"the driver of {', '.join(redriven)} changes with a reset, not "
                           "while the application runs (POST /api/run/reset after saving)")


def _estimation_parts(spec: ProjectSpec) -> list[Any]:
    return [(b.name, b.uncertainty) for b in _bodies_of(spec) if b.uncertainty is not None]


def _cascade(bodies: _Diff, frames: _Diff, vkcs: _Diff, ccs: _Diff) -> None:
    """Bodies whose model changed are added again, and with them their frames, the VKCs
    on those and the CCs on those VKCs (or on the robot's joints)."""
    for name, body in bodies.new.items():
        old = bodies.old.get(name)
        if old is not None and (type(old) is not type(body) or old.model != body.model or (
                isinstance(body, ObjectSpec) and old.parameters != body.parameters)):
            bodies.readd.add(name)
    frames.readd |= {n for n, f in frames.old.items() if f.body in bodies.readd}
    # a frame moved to another body or segment is replaced in place (its VKCs follow)
    vkcs.readd |= {n for n, v in vkcs.old.items() if {v.o1, v.o2} & frames.readd}
    robots = tuple(f"{b}." for b in bodies.readd)
    ccs.readd |= {n for n, c in ccs.old.items() if c.vkc in vkcs.readd or any(
        o.startswith(robots) for o in (c.outputs or ()))}


def _removals(plan: SpecEdit, bodies: _Diff, frames: _Diff, vkcs: _Diff, ccs: _Diff) -> None:
    """Remove what went (users first); each undo adds it back from the old spec."""
    for name in ccs.gone:
        plan.add(f"remove CC {name}", _call("remove_constraint_controller", name),
                 _add_cc(ccs.old[name]))
    for name in vkcs.gone:
        plan.add(f"remove VKC {name}", _call("remove_virtual_kinematic_chain", name),
                 _add_vkc(vkcs.old[name]))
    for name in frames.gone:
        plan.add(f"remove frame {name}", _call("remove_object_frame", name),
                 _add_frame(frames.old[name]))
    for name in bodies.gone:
        plan.add(f"remove {name}", _call("remove_body", name),
                 _add_body(bodies.old[name], None))


def _bodies(plan: SpecEdit, bodies: _Diff, project_dir: Path | None) -> None:
    """Moved bases, changed motions, and the new bodies (loaded now)."""
    for name in bodies.changed:
        old, new = bodies.old[name], bodies.new[name]
        if old.base != new.base:
            plan.add(f"move {name}", _place(new), _place(old))
        if isinstance(new, ObjectSpec) and isinstance(old, ObjectSpec) and (
                old.motion != new.motion):
            plan.add(f"motion of {name}", _call("set_motion", name, motion_of(new)),
                     _call("set_motion", name, motion_of(old)))
    for name in bodies.came:
        loaded = load_body(bodies.new[name], project_dir)
        plan.add(f"add {name}", _add_body(bodies.new[name], loaded),
                 _call("remove_body", name))

