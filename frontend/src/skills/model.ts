// Pure operations on the skill model (no React): find, add, rename and delete states and
// transitions, keep references (targets, initial states, monitor scopes) consistent, and
// read the live frame's active states of a machine.
import type { SkillMachine, SkillState, SkillTransition } from "./types";

/** The graph node (and edge id part) of a machine's "from anywhere" transitions. */
export const ANYWHERE = "__anywhere__";

export function cloneMachines(machines: SkillMachine[]): SkillMachine[] {
  return JSON.parse(JSON.stringify(machines)) as SkillMachine[];
}

/** Every state of a machine, depth first. */
export function allStates(states: SkillState[]): SkillState[] {
  return states.flatMap((s) => [s, ...allStates(s.states)]);
}

export function findState(machine: SkillMachine, name: string): SkillState | null {
  return allStates(machine.states).find((s) => s.name === name) ?? null;
}

/** The parent of the state named `name` (null: top level), or undefined when unknown. */
export function parentOf(machine: SkillMachine, name: string): SkillState | null | undefined {
  if (machine.states.some((s) => s.name === name)) return null;
  for (const s of allStates(machine.states)) if (s.states.some((c) => c.name === name)) return s;
  return undefined;
}

/** The list of states inside `scope` (null: the machine's top level). */
export function statesIn(machine: SkillMachine, scope: string | null): SkillState[] {
  if (scope === null) return machine.states;
  return findState(machine, scope)?.states ?? machine.states;
}

/** The transitions of `state` (null: the machine's "from anywhere" ones). */
export function transitionsOf(machine: SkillMachine, state: string | null): SkillTransition[] {
  if (state === null) return machine.transitions;
  return findState(machine, state)?.transitions ?? [];
}

export function uniqueStateName(machine: SkillMachine, base = "State"): string {
  const names = new Set(allStates(machine.states).map((s) => s.name));
  for (let i = 1; ; i++) if (!names.has(`${base}${i}`)) return `${base}${i}`;
}

export function newState(name: string): SkillState {
  return { name, initial: null, final: false, end: false, entry: [], exit: [], do: [], states: [], transitions: [] };
}

export function newTransition(target: string | null): SkillTransition {
  return { target, event: null, when_all: [], after: null, guard: null, actions: [] };
}

/** Rename a state; targets, initial states and monitor scopes follow. */
export function renameState(machine: SkillMachine, from: string, to: string): void {
  const state = findState(machine, from);
  if (!state) return;
  state.name = to;
  const fix = (t: SkillTransition) => { if (t.target === from) t.target = to; };
  machine.transitions.forEach(fix);
  for (const s of allStates(machine.states)) {
    s.transitions.forEach(fix);
    if (s.initial === from) s.initial = to;
  }
  if (machine.initial === from) machine.initial = to;
  for (const m of machine.monitors) if (m.state === from) m.state = to;
}

/** Delete a state (and its sub-states) and every transition that leads to it. */
export function deleteState(machine: SkillMachine, name: string): void {
  const parent = parentOf(machine, name);
  if (parent === undefined) return;
  const list = parent === null ? machine.states : parent.states;
  const gone = new Set(allStates(list.filter((s) => s.name === name)).map((s) => s.name));
  list.splice(list.findIndex((s) => s.name === name), 1);
  const keep = (t: SkillTransition) => !t.target || !gone.has(t.target);
  machine.transitions = machine.transitions.filter(keep);
  for (const s of allStates(machine.states)) {
    s.transitions = s.transitions.filter(keep);
    if (s.initial && gone.has(s.initial)) s.initial = null;
  }
  if (parent && parent.initial === null && parent.states.length) parent.initial = null;
  if (machine.initial && gone.has(machine.initial)) machine.initial = null;
  machine.monitors = machine.monitors.filter((m) => !m.state || !gone.has(m.state));
}

/** The initial state of a list of states: `initial` when given, else the first. */
export function initialOf(states: SkillState[], initial: string | null): string | null {
  return initial ?? states[0]?.name ?? null;
}

/** A transition's label: its event(s), after and guard. */
export function transitionLabel(t: SkillTransition): string {
  const parts: string[] = [];
  if (t.event) parts.push(t.event);
  if (t.when_all.length) parts.push(`all[${t.when_all.join(", ")}]`);
  if (t.after !== null) parts.push(`after ${t.after} s`);
  if (t.guard) parts.push(`[${t.guard}]`);
  return parts.join(" ") || "(no trigger)";
}

/** The frame key of a machine's states: the composite task's are the iTaSC level's. */
export function frameKey(machine: { kind: string; name: string }): string {
  return machine.kind === "composite_task" ? "itasc" : machine.name;
}

/** The active state names of machine `key` in a live frame's `fsm` list ("machine:state"). */
export function activeIn(fsm: readonly string[], key: string): string[] {
  const prefix = `${key}:`;
  return fsm.filter((s) => s.startsWith(prefix)).map((s) => s.slice(prefix.length));
}

/** The events the active states of a machine wait for (theirs, their ancestors', and the
 * machine's "from anywhere" transitions), without e_done. */
export function listenedEvents(machine: SkillMachine, active: string[]): string[] {
  const events = new Set<string>();
  const add = (t: SkillTransition) => { for (const e of [t.event, ...t.when_all]) if (e && e !== "e_done") events.add(e); };
  for (const name of active) findState(machine, name)?.transitions.forEach(add);
  if (active.some((n) => findState(machine, n))) machine.transitions.forEach(add);
  return [...events].sort();
}

/** The file of a new task FSM: TraceOnTable → tasks/trace_on_table.yaml (as the engine names it). */
export function taskFileName(name: string): string {
  const snake = name.replace(/([a-z0-9])([A-Z])/g, "$1_$2").toLowerCase().replace(/[^a-z0-9_]+/g, "_").replace(/^_+|_+$/g, "") || "task";
  return `tasks/${snake}.yaml`;
}

/** Transitions taken between two successive active-state sets: from a left state to an
 * entered one. When several lead there, those on a `recent` event (sent just before) win,
 * then the timed ones. Returns edge ids `t:<source>:<index>` (source ANYWHERE for from anywhere). */
export function takenTransitions(machine: SkillMachine, before: string[], after: string[], recent: string[] = []): string[] {
  const entered = after.filter((s) => !before.includes(s));
  const left = before.filter((s) => !after.includes(s));
  if (!entered.length) return [];
  const found: [string, SkillTransition][] = [];
  for (const source of left) {
    findState(machine, source)?.transitions.forEach((t, i) => { if (t.target && entered.includes(t.target)) found.push([`t:${source}:${i}`, t]); });
  }
  if (!found.length) machine.transitions.forEach((t, i) => { if (t.target && entered.includes(t.target)) found.push([`t:${ANYWHERE}:${i}`, t]); });
  const onEvent = found.filter(([, t]) => t.event !== null && recent.includes(t.event));
  const timed = found.filter(([, t]) => t.after !== null);
  const chosen = onEvent.length ? onEvent : timed.length && found.length > 1 ? timed : found;
  return chosen.map(([id]) => id);
}
