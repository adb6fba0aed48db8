// The side form of the skill editor for the selected element: the machine (name, task,
// external events, monitors), a state (name, initial, final, entry/exit/do actions) or a
// transition (trigger: event from the known events or a new one, after, guard, when_all;
// target; actions). Every change goes through `edit`, which copies the model first.
import { ActionsEditor, CommitInput } from "./ActionsEditor";
import { allStates, deleteState, findState, initialOf, parentOf, renameState, transitionsOf } from "./model";
import type { SkillCatalogue, SkillMachine, SkillSelection, SkillTransition } from "./types";

export interface InspectorProps {
  machine: SkillMachine; selection: SkillSelection; catalogue: SkillCatalogue; events: string[];
  edit: (change: (m: SkillMachine) => void, what: string) => void;
  select: (s: SkillSelection) => void;
  readOnly?: boolean;
}

const NAME = /^[A-Za-z_][A-Za-z0-9_]*$/;

function splitNames(text: string): string[] {
  return text.split(/[,\s]+/).map((s) => s.trim()).filter(Boolean);
}

function MachineForm({ machine, catalogue, edit, select }: InspectorProps) {
  const states = allStates(machine.states).map((s) => s.name);
  return (
    <div className="form" data-testid="skill-machine-form">
      <h3>{machine.kind === "composite_task" ? "Composite task" : "Task FSM"} {machine.name}</h3>
      <div className="muted">file: skills/{machine.file}</div>
      <label className="skill-param"><span>name</span><CommitInput value={machine.name} testid="skill-machine-name" commit={(t) => { if (t.trim()) edit((m) => { m.name = t.trim(); }, "renamed the machine"); }} /></label>
      {machine.kind === "task" && (
        <label className="skill-param"><span>task (CC)</span>
          <select value={machine.task ?? ""} data-testid="skill-machine-task" onChange={(e) => edit((m) => { m.task = e.target.value || null; }, "set the task")}>
            <option value="">(none)</option>{Object.keys(catalogue.tasks).map((t) => <option key={t}>{t}</option>)}
          </select></label>
      )}
      <label className="skill-param"><span>initial</span>
        <select value={machine.initial ?? ""} data-testid="skill-machine-initial" onChange={(e) => edit((m) => { m.initial = e.target.value || null; }, "set the initial state")}>
          <option value="">(the first: {machine.states[0]?.name ?? "none"})</option>{machine.states.map((s) => <option key={s.name}>{s.name}</option>)}
        </select></label>
      <label className="skill-param"><span title="events the user sends (buttons while running)">external events</span>
        <CommitInput value={machine.external_events.join(", ")} testid="skill-external" placeholder="e_next, ..." commit={(t) => edit((m) => { m.external_events = splitNames(t); }, "set the external events")} /></label>
      <div className="section">
        <div className="section-head">Monitors <button className="small" data-testid="skill-add-monitor" onClick={() => { edit((m) => { m.monitors.push({ name: `monitor${m.monitors.length + 1}`, when: "time > 1.0", raise: "e_event", state: null }); }, "added a monitor"); select({ kind: "monitor", index: machine.monitors.length }); }}>+ monitor</button></div>
        {machine.monitors.length === 0 && <div className="muted">none</div>}
        {machine.monitors.map((mon, i) => (
          <div key={i} className="skill-list-item" onClick={() => select({ kind: "monitor", index: i })}>{mon.name}: <code>{mon.when}</code> → {mon.raise}{mon.state ? ` (in ${mon.state})` : ""}</div>
        ))}
      </div>
      <div className="muted">{states.length} state(s). Add states with “+ state”, connect them by dragging from the right handle of a state to another.</div>
    </div>
  );
}

function MonitorForm({ machine, selection, edit, select }: InspectorProps) {
  if (selection.kind !== "monitor") return null;
  const mon = machine.monitors[selection.index];
  if (!mon) return <div className="empty">The monitor is gone.</div>;
  const set = (change: (m: typeof mon) => void, what: string) => edit((m) => change(m.monitors[selection.index]), what);
  return (
    <div className="form" data-testid="skill-monitor-form">
      <h3>Monitor {mon.name}</h3>
      <label className="skill-param"><span>name</span><CommitInput value={mon.name} testid="skill-monitor-name" commit={(t) => set((m) => { m.name = t.trim(); }, "renamed a monitor")} /></label>
      <label className="skill-param"><span title="a condition: error(CC) < 0.001 for 0.5 s, feature(VKC.d) > 0.3, time > 2">when</span><CommitInput value={mon.when} testid="skill-monitor-when" commit={(t) => set((m) => { m.when = t; }, "changed a monitor's condition")} /></label>
      <label className="skill-param"><span>raise</span><CommitInput value={mon.raise} list="skill-known-events" testid="skill-monitor-raise" commit={(t) => set((m) => { m.raise = t.trim(); }, "changed a monitor's event")} /></label>
      <label className="skill-param"><span>armed in</span>
        <select value={mon.state ?? ""} onChange={(e) => set((m) => { m.state = e.target.value || null; }, "changed a monitor's state")} data-testid="skill-monitor-state">
          <option value="">(always while running)</option>{allStates(machine.states).map((s) => <option key={s.name}>{s.name}</option>)}
        </select></label>
      <div className="buttons">
        <button className="danger" onClick={() => { edit((m) => { m.monitors.splice(selection.index, 1); }, "deleted a monitor"); select({ kind: "machine" }); }} data-testid="skill-delete-monitor">Delete monitor</button>
      </div>
    </div>
  );
}

function StateForm({ machine, selection, catalogue, edit, select }: InspectorProps) {
  if (selection.kind !== "state") return null;
  const state = findState(machine, selection.name);
  if (!state) return <div className="empty">The state is gone.</div>;
  const parent = parentOf(machine, state.name) ?? null;
  const siblings = parent ? parent.states : machine.states;
  const isInitial = initialOf(siblings, parent ? parent.initial : machine.initial) === state.name;
  const set = (change: (s: NonNullable<typeof state>, m: SkillMachine) => void, what: string) =>
    edit((m) => { const s = findState(m, state.name); if (s) change(s, m); }, what);
  const rename = (text: string) => {
    const to = text.trim();
    if (!to || to === state.name) return;
    if (!NAME.test(to) || findState(machine, to)) { window.alert(findState(machine, to) ? `A state ${to} exists already` : "A state name is letters, digits and _"); return; }
    edit((m) => renameState(m, state.name, to), `renamed ${state.name} to ${to}`);
    select({ kind: "state", name: to });
  };
  return (
    <div className="form" data-testid="skill-state-form">
      <h3>State {state.name}</h3>
      <label className="skill-param"><span>name</span><CommitInput value={state.name} testid="skill-state-name" commit={rename} /></label>
      <div className="skill-flags">
        <label><input type="checkbox" checked={isInitial} disabled={isInitial} data-testid="skill-state-initial" onChange={() => edit((m) => { const p = parentOf(m, state.name); if (p) p.initial = state.name; else m.initial = state.name; }, `made ${state.name} the initial state`)} /> initial</label>
        <label title="entering it raises e_done"><input type="checkbox" checked={state.final} data-testid="skill-state-final" onChange={(e) => set((s) => { s.final = e.target.checked; }, "changed final")} /> final</label>
        <label title="an intended end: the FSM rests here on purpose, its work done (no warning; the studio and the report say done; unlike final it raises no e_done)"><input type="checkbox" checked={state.end === true} data-testid="skill-state-end" onChange={(e) => set((s) => { s.end = e.target.checked; }, "changed intended end")} /> intended end</label>
        <button className="small" data-testid="skill-add-substate" title="Add a sub-state (makes this a composite state)" onClick={() => set((s, m) => { const names = new Set(allStates(m.states).map((x) => x.name)); let i = 1; while (names.has(`${s.name}_${i}`)) i++; s.states.push({ name: `${s.name}_${i}`, initial: null, final: false, end: false, entry: [], exit: [], do: [], states: [], transitions: [] }); }, "added a sub-state")}>+ sub-state</button>
      </div>
      <ActionsEditor title="entry" actions={state.entry} change={(a) => set((s) => { s.entry = a; }, "changed entry actions")} catalogue={catalogue} defaultTask={machine.task} testid="skill-entry" />
      <ActionsEditor title="exit" actions={state.exit} change={(a) => set((s) => { s.exit = a; }, "changed exit actions")} catalogue={catalogue} defaultTask={machine.task} testid="skill-exit" />
      <ActionsEditor title="do (every step)" actions={state.do} change={(a) => set((s) => { s.do = a; }, "changed do actions")} catalogue={catalogue} defaultTask={machine.task} testid="skill-do" />
      <div className="section">
        <div className="section-head">Transitions</div>
        {state.transitions.map((t, i) => <div key={i} className="skill-list-item" onClick={() => select({ kind: "transition", state: state.name, index: i })} data-testid={`skill-state-transition-${i}`}>→ {t.target ?? "?"} <span className="muted">{t.event ?? (t.after !== null ? `after ${t.after} s` : t.guard ?? "")}</span></div>)}
        <button className="small" data-testid="skill-add-transition" onClick={() => { set((s) => { s.transitions.push({ target: state.name, event: null, when_all: [], after: null, guard: null, actions: [] }); }, "added a transition"); select({ kind: "transition", state: state.name, index: state.transitions.length }); }}>+ transition</button>
      </div>
      <div className="buttons">
        <button className="danger" data-testid="skill-delete-state" onClick={() => { edit((m) => deleteState(m, state.name), `deleted state ${state.name}`); select({ kind: "machine" }); }}>Delete state</button>
      </div>
    </div>
  );
}

type Trigger = "event" | "after" | "guard" | "when_all";
function triggerOf(t: SkillTransition): Trigger {
  if (t.event !== null) return "event";
  if (t.after !== null) return "after";
  if (t.when_all.length) return "when_all";
  if (t.guard !== null) return "guard";
  return "event";
}

function TransitionForm({ machine, selection, catalogue, events, edit, select }: InspectorProps) {
  if (selection.kind !== "transition") return null;
  const list = transitionsOf(machine, selection.state);
  const t = list[selection.index];
  if (!t) return <div className="empty">The transition is gone.</div>;
  const set = (change: (x: SkillTransition, m: SkillMachine) => void, what: string) =>
    edit((m) => { const x = transitionsOf(m, selection.state)[selection.index]; if (x) change(x, m); }, what);
  const trigger = triggerOf(t);
  const targets = allStates(machine.states);
  const setEvent = (text: string) => {
    const name = text.trim();
    set((x, m) => {
      x.event = name || null;
      // a name nothing raises and no machine listens for: the user sends it
      if (name && !events.includes(name) && !m.external_events.includes(name)) m.external_events.push(name);
    }, `event ${name}`);
  };
  return (
    <div className="form" data-testid="skill-transition-form">
      <h3>Transition {selection.state ?? "from anywhere"} → {t.target ?? "?"}</h3>
      <label className="skill-param"><span>trigger</span>
        <select value={trigger} data-testid="skill-trigger" onChange={(e) => set((x) => {
          const v = e.target.value as Trigger;
          x.event = null; x.after = null; x.when_all = [];
          if (v === "after") x.after = 1.0; else if (v === "guard") x.guard = x.guard ?? "time_in_state > 1.0";
        }, "changed the trigger")}>
          <option value="event">an event</option><option value="after">after a time</option><option value="when_all">all of these events</option><option value="guard">a condition (guard only)</option>
        </select></label>
      {trigger === "event" && <label className="skill-param"><span title="pick a known event or type a new one (a new one is declared external: the user sends it)">event</span><CommitInput value={t.event ?? ""} list="skill-known-events" testid="skill-event" placeholder="pick or type, e.g. e_next" commit={setEvent} /></label>}
      {trigger === "after" && <label className="skill-param"><span>after [s]</span><CommitInput className="num" value={t.after === null ? "" : String(t.after)} testid="skill-after" commit={(v) => { const n = Number(v); if (v.trim() && Number.isFinite(n)) set((x) => { x.after = n; }, "changed after"); }} /></label>}
      {trigger === "when_all" && <label className="skill-param"><span>all of</span><CommitInput value={t.when_all.join(", ")} list="skill-known-events" testid="skill-when-all" commit={(v) => set((x) => { x.when_all = splitNames(v); }, "changed when_all")} /></label>}
      <label className="skill-param"><span title="a condition that must hold too: error(CC_x) < 0.002, time_in_state > 1">guard</span><CommitInput value={t.guard ?? ""} testid="skill-guard" placeholder="(none)" commit={(v) => set((x) => { x.guard = v.trim() || null; }, "changed the guard")} /></label>
      <label className="skill-param"><span>target</span>
        <select value={t.target ?? ""} data-testid="skill-target" onChange={(e) => set((x) => { x.target = e.target.value || null; }, "changed the target")}>
          <option value="">(none)</option>{targets.map((s) => <option key={s.name}>{s.name}</option>)}
        </select></label>
      <ActionsEditor title="actions (between exit and entry)" actions={t.actions} change={(a) => set((x) => { x.actions = a; }, "changed transition actions")} catalogue={catalogue} defaultTask={machine.task} testid="skill-transition-actions" />
      <div className="buttons">
        <button className="danger" data-testid="skill-delete-transition" onClick={() => { edit((m) => { transitionsOf(m, selection.state).splice(selection.index, 1); }, "deleted a transition"); select(selection.state ? { kind: "state", name: selection.state } : { kind: "machine" }); }}>Delete transition</button>
      </div>
    </div>
  );
}

export function SkillInspector(props: InspectorProps) {
  const { selection, readOnly } = props;
  if (readOnly) return <div className="empty">The application and iTaSC levels are the engine's lifecycle FSMs: shown, not edited. The iTaSC level's Running state holds the composite task.</div>;
  if (selection.kind === "state") return <StateForm {...props} />;
  if (selection.kind === "transition") return <TransitionForm {...props} />;
  if (selection.kind === "monitor") return <MonitorForm {...props} />;
  return <MachineForm {...props} />;
}
