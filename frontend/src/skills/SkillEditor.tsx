// The "Skills" workspace: the three levels of FSMs of the project. A side list of the
// levels (application and iTaSC: the engine's lifecycle, read-only; the composite-task FSM;
// each task FSM), the graph of the chosen one, the form of the selected element, the
// issues of the draft (validated by the back end as you edit) and, while running, the
// live states, event buttons, event log and state timeline.
import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import { api, ApiError, errorPlace } from "../api";
import { SAVE_SKILLS_EVENT, type WorkspaceProps } from "../workspaces";
import { runUnderWay, useLive } from "../store";
import { SkillGraph } from "./Graph";
import { SkillInspector } from "./SkillInspector";
import { SkillTimeline, historyOf } from "./Timeline";
import { activeIn, cloneMachines, findState, frameKey, listenedEvents, newState, newTransition, parentOf, statesIn, takenTransitions, taskFileName, transitionsOf, uniqueStateName } from "./model";
import type { LifecycleMachine, SaveAnswer, SkillCatalogue, SkillIssue, SkillMachine, SkillSelection, SkillsDocument, ValidationAnswer, SkillEvents } from "./types";

const VALIDATE_DELAY_MS = 350;
const FLASH_MS = 1500;

/** A lifecycle FSM of the engine as a (read-only) machine of the model. */
function lifecycleMachine(l: LifecycleMachine): SkillMachine {
  const tr = (t: LifecycleMachine["transitions"][number]) => ({ target: t.target, event: t.event, when_all: t.when_all, after: t.after, guard: null, actions: [] });
  return {
    file: `@${l.level}`, kind: "task", name: l.name, task: null, initial: l.initial, external_events: [], priority_events: [],
    states: l.states.map((s) => ({ ...newState(s.name), transitions: s.transitions.map(tr) })),
    transitions: l.transitions.map(tr), monitors: [],
  };
}

export function SkillEditor({ ctx }: WorkspaceProps) {
  const { live } = ctx;
  historyOf(live);
  const [catalogue, setCatalogue] = useState<SkillCatalogue | null>(null);
  const [saved, setSaved] = useState<SkillMachine[] | null>(null);
  const [draft, setDraft] = useState<SkillMachine[] | null>(null);
  const [past, setPast] = useState<SkillMachine[][]>([]);
  const [loadError, setLoadError] = useState<string | null>(null);
  const [current, setCurrent] = useState<string>("");
  const [scope, setScope] = useState<string | null>(null);
  const [selection, setSelection] = useState<SkillSelection>({ kind: "machine" });
  const [issues, setIssues] = useState<SkillIssue[]>([]);
  const [events, setEvents] = useState<SkillEvents | null>(null);
  const [checking, setChecking] = useState(false);
  const [saving, setSaving] = useState(false);
  const [message, setMessage] = useState<string | null>(null);
  const [flashing, setFlashing] = useState<Set<string>>(new Set());
  // the transitions taken last in each machine ("file|id"): marked until that machine moves on
  const [lastTaken, setLastTaken] = useState<Record<string, string[]>>({});
  const [newTask, setNewTask] = useState<{ name: string; task: string } | null>(null);
  useLive(live);

  const load = useCallback(async () => {
    try {
      const [doc, cat] = await Promise.all([api<SkillsDocument>("GET", "/api/skills/model"), api<SkillCatalogue>("GET", "/api/skills/catalogue")]);
      setCatalogue(cat); setSaved(doc.machines); setDraft(cloneMachines(doc.machines)); setEvents(cat.events);
      setCurrent((c) => c || doc.machines[0]?.file || "@application");
      if (doc.issues.length) setIssues(doc.issues);
    } catch (e) { setLoadError(e instanceof Error ? e.message : String(e)); }
  }, []);
  useEffect(() => { void load(); }, [load]);

  // validation as you edit (debounced)
  useEffect(() => {
    if (!draft) return;
    const timer = window.setTimeout(async () => {
      setChecking(true);
      try {
        const answer = await api<ValidationAnswer>("POST", "/api/skills/validate", { machines: draft });
        setIssues(answer.issues); setEvents(answer.events);
      } catch (e) {
        setIssues([{ severity: "error", message: e instanceof ApiError ? `${e.message}${errorPlace(e)}` : String(e), file: "", line: null, column: null, element: { machine: "", state: null, transition: null, monitor: null } }]);
      } finally { setChecking(false); }
    }, VALIDATE_DELAY_MS);
    return () => window.clearTimeout(timer);
  }, [draft]);

  const lifecycle = useMemo(() => (catalogue?.lifecycle ?? []).map(lifecycleMachine), [catalogue]);
  const machines = draft ?? [];
  const readOnly = current.startsWith("@");
  const machine = readOnly ? lifecycle.find((m) => m.file === current) ?? null : machines.find((m) => m.file === current) ?? null;

  // live: active states, taken transitions flash
  const fsm = live.frame?.fsm ?? [];
  const previous = useRef<Record<string, string[]>>({});
  const fsmKey = fsm.join("|");
  useEffect(() => {
    const ids: string[] = [];
    const all = [...machines, ...lifecycle];
    const frameTime = live.frame?.t ?? 0;
    const recent = live.events.filter((e) => e.t >= frameTime - 1.0).map((e) => e.name);
    for (const m of all) {
      const key = m.file.startsWith("@") ? m.name : frameKey(m);
      const now = activeIn(fsm, key);
      const before = previous.current[m.file];
      if (before && before.join() !== now.join()) {
        const taken = takenTransitions(m, before, now, recent);
        if (taken.length) setLastTaken((last) => ({ ...last, [m.file]: taken }));
        for (const id of taken) ids.push(`${m.file}|${id}`);
      }
      previous.current[m.file] = now;
    }
    if (!ids.length) return;
    setFlashing((f) => new Set([...f, ...ids]));
    const timer = window.setTimeout(() => setFlashing((f) => { const n = new Set(f); ids.forEach((i) => n.delete(i)); return n; }), FLASH_MS);
    return () => window.clearTimeout(timer);
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [fsmKey]);

  const edit = useCallback((change: (m: SkillMachine) => void, what: string) => {
    setDraft((d) => {
      if (!d) return d;
      const next = cloneMachines(d);
      const m = next.find((x) => x.file === current);
      if (!m) return d;
      change(m);
      setPast((p) => [...p.slice(-50), d]);
      return next;
    });
    setMessage(what);
  }, [current]);

  const undo = () => { setPast((p) => { if (!p.length) return p; setDraft(p[p.length - 1]); return p.slice(0, -1); }); };

  // set below, once `save` exists (hooks come before the early returns)
  const saveShortcut = useRef<() => void>(() => undefined);
  useEffect(() => {
    const onSave = () => saveShortcut.current();
    window.addEventListener(SAVE_SKILLS_EVENT, onSave);
    return () => window.removeEventListener(SAVE_SKILLS_EVENT, onSave);
  }, []);
  if (loadError) return <div className="empty">The skills could not be loaded: {loadError}</div>;
  if (!draft || !catalogue) return <div className="empty">Loading the skills…</div>;

  const unsaved = JSON.stringify(draft) !== JSON.stringify(saved);
  const errors = issues.filter((i) => i.severity === "error");
  const knownEvents = [...new Set([...(events?.known ?? []), ...(events?.listened ?? []).map((e) => e.event)])].filter((e) => e !== "e_done").sort();
  const activeKey = machine ? (readOnly ? machine.name : frameKey(machine)) : "";
  const active = new Set(machine ? activeIn(fsm, activeKey) : []);
  const lastTakenHere = new Set(lastTaken[current] ?? []);
  const flashHere = new Set([...flashing].filter((f) => f.startsWith(`${current}|`)).map((f) => f.slice(current.length + 1)));
  const running = runUnderWay(live.frame);
  const buttons = machine && !readOnly ? listenedEvents(machine, [...active]) : [];
  const allButtons = [...new Set(machines.flatMap((m) => listenedEvents(m, activeIn(fsm, frameKey(m)))))].sort();

  const choose = (file: string) => { setCurrent(file); setScope(null); setSelection({ kind: "machine" }); };
  const select = (s: SkillSelection) => {
    setSelection(s);
  };
  const addState = () => {
    if (!machine || readOnly) return;
    const name = uniqueStateName(machine);
    edit((m) => { const list = scope === null ? m.states : findState(m, scope)?.states ?? m.states; list.push(newState(name)); }, `added state ${name}`);
    setSelection({ kind: "state", name });
  };
  const connect = (source: string | null, target: string) => {
    if (!machine) return;
    const index = transitionsOf(machine, source).length;
    edit((m) => { transitionsOf(m, source).push(newTransition(target)); }, `connected ${source ?? "anywhere"} → ${target}`);
    setSelection({ kind: "transition", state: source, index });
  };
  const openIssue = (issue: SkillIssue) => {
    const ref = issue.element;
    if (!ref.machine) return;
    const m = machines.find((x) => x.file === ref.machine);
    if (!m) return;
    setCurrent(m.file);
    const stateScope = ref.state ? parentOf(m, ref.state)?.name ?? null : null;
    setScope(stateScope);
    if (ref.monitor !== null) setSelection({ kind: "monitor", index: ref.monitor });
    else if (ref.transition !== null) setSelection({ kind: "transition", state: ref.state, index: ref.transition });
    else if (ref.state) setSelection({ kind: "state", name: ref.state });
    else setSelection({ kind: "machine" });
  };
  const save = async () => {
    setSaving(true);
    try {
      const answer = await api<SaveAnswer>("PUT", "/api/skills/model", { machines: draft });
      setSaved(answer.machines); setDraft(cloneMachines(answer.machines)); setIssues(answer.issues);
      const text = answer.written.length ? `saved ${answer.written.join(", ")}${answer.reloaded ? " and reloaded the skills" : ""}` : "the skill files are unchanged";
      setMessage(text); ctx.log("info", text);
      const cat = await api<SkillCatalogue>("GET", "/api/skills/catalogue"); setCatalogue(cat);
    } catch (e) {
      const text = e instanceof ApiError ? e.message : String(e);
      setMessage(`not saved: ${text}`); ctx.log("error", `save skills: ${text}`);
    } finally { setSaving(false); }
  };
  // Ctrl+S in this workspace (App raises SAVE_SKILLS_EVENT): save, as the button would
  saveShortcut.current = () => { if (!saving && unsaved && !errors.length) void save(); };
  const send = async (event: string) => {
    try { await api("POST", "/api/events", { name: event }); ctx.log("event", `sent ${event}`); }
    catch (e) { const text = e instanceof ApiError ? e.message : String(e); setMessage(`event ${event}: ${text}`); ctx.log("error", `event ${event}: ${text}`); }
  };
  const createTask = () => {
    if (!newTask) return;
    const name = newTask.name.trim();
    if (!/^[A-Za-z_][A-Za-z0-9_]*$/.test(name) || machines.some((m) => m.name === name)) { setMessage("a task FSM needs a new name of letters, digits and _"); return; }
    const file = taskFileName(name);
    if (machines.some((m) => m.file === file)) { setMessage(`${file} exists already`); return; }
    const m: SkillMachine = { file, kind: "task", name, task: newTask.task || null, initial: null, external_events: [], priority_events: [], states: [newState("Waiting")], transitions: [], monitors: [] };
    setPast((p) => [...p, draft]); setDraft([...draft, m]); setNewTask(null); choose(file);
  };
  const createComposite = () => {
    const m: SkillMachine = { file: "composite_task.yaml", kind: "composite_task", name: ctx.draft.name, task: null, initial: null, external_events: [], priority_events: [], states: [], transitions: [], monitors: [] };
    setPast((p) => [...p, draft]); setDraft([m, ...draft]); choose(m.file);
  };
  const issuesOf = (file: string) => issues.filter((i) => i.element.machine === file);
  const scopePath: string[] = [];
  if (machine && scope) { let s: string | null = scope; while (s) { scopePath.unshift(s); s = parentOf(machine, s)?.name ?? null; } }
  const levelButton = (file: string, label: string, hint: string, key: string) => {
    const count = issuesOf(file).filter((i) => i.severity === "error").length;
    const states = activeIn(fsm, key);
    return (
      <button key={file} className={`skill-level${current === file ? " active" : ""}`} onClick={() => choose(file)} data-testid={`skill-level-${label}`} title={hint}>
        <span className="skill-level-name">{label}</span>
        {count > 0 && <span className="skill-badge" title={`${count} error(s)`}>{count}</span>}
        {states.length > 0 && <span className="skill-level-active">{states[states.length - 1]}</span>}
      </button>
    );
  };
  const composite = machines.find((m) => m.kind === "composite_task");

  return (
    <div className="skills" data-testid="skill-editor">
      <datalist id="skill-known-events">{knownEvents.map((e) => <option key={e} value={e} />)}</datalist>
      <nav className="skill-levels">
        <div className="tree-head">Application &amp; iTaSC</div>
        {lifecycle.map((m) => levelButton(m.file, m.name, `the ${m.name} level's lifecycle FSM (the engine's; read-only)`, m.name))}
        <div className="tree-head">Composite task</div>
        {composite ? levelButton(composite.file, composite.name, "the composite-task FSM: sub-states of the iTaSC level's Running", "itasc")
          : <button className="small" onClick={createComposite} data-testid="skill-new-composite">+ composite task</button>}
        <div className="tree-head">Task FSMs <button className="small" onClick={() => setNewTask({ name: "", task: Object.keys(catalogue.tasks)[0] ?? "" })} data-testid="skill-new-task" title="A new task FSM (skills/tasks/<name>.yaml)">+</button></div>
        {machines.filter((m) => m.kind === "task").map((m) => levelButton(m.file, m.name, `task FSM of ${m.task ?? "no task"} (skills/${m.file})`, m.name))}
        {newTask && (
          <div className="skill-new-task form" data-testid="skill-new-task-form">
            <input type="text" placeholder="TraceOnTable" value={newTask.name} onChange={(e) => setNewTask({ ...newTask, name: e.target.value })} data-testid="skill-new-task-name" />
            <select value={newTask.task} onChange={(e) => setNewTask({ ...newTask, task: e.target.value })} data-testid="skill-new-task-cc">{Object.keys(catalogue.tasks).map((t) => <option key={t}>{t}</option>)}</select>
            <div className="buttons"><button className="small" onClick={() => setNewTask(null)}>Cancel</button><button className="small primary" onClick={createTask} data-testid="skill-new-task-create">Create</button></div>
          </div>
        )}
      </nav>
      <section className="skill-center">
        <div className="skill-toolbar">
          <b>{machine ? machine.name : "—"}</b>
          {unsaved && <span className="dirty skill-unsaved" title="unsaved changes of the skill files" data-testid="skill-unsaved">● unsaved</span>}
          {scopePath.length > 0 && <span className="skill-crumbs"><button className="small" onClick={() => setScope(null)}>top</button>{scopePath.map((s) => <button key={s} className="small" onClick={() => setScope(s)}>▸ {s}</button>)}</span>}
          {!readOnly && <button onClick={addState} data-testid="skill-add-state" title="Add a state here">+ state</button>}
          <button onClick={undo} disabled={!past.length} title="Undo the last skill edit" data-testid="skill-undo">↶ Undo</button>
          <button className="primary" onClick={save} disabled={saving || !unsaved} data-testid="skill-save" title={errors.length ? "Fix the errors first" : "Write the skill files (comments kept) and reload the skills (Ctrl+S)"}>{saving ? "Saving…" : "Save skills"}</button>
          <span className="muted" data-testid="skill-message">{checking ? "checking…" : message ?? ""}</span>
        </div>
        {machine ? (
          <SkillGraph machine={machine} scope={scope} selection={selection} select={select} openScope={(s) => { setScope(s); setSelection({ kind: "machine" }); }} connect={readOnly ? undefined : connect} active={active} flashing={flashHere} lastTaken={lastTakenHere} readOnly={readOnly} />
        ) : <div className="empty">Choose a level on the left.</div>}
        <div className="skill-bottom">
          <div className="skill-issues" data-testid="skill-issues">
            <div className="section-head">Issues {errors.length ? <span className="skill-badge">{errors.length}</span> : <span className="ok-mark" data-testid="skill-valid">✓ no errors</span>}</div>
            {issues.map((i, k) => (
              <div key={k} className={`skill-issue ${i.severity}`} onClick={() => openIssue(i)} data-testid="skill-issue" title="Select the element at fault">
                <span className="skill-issue-where">{i.element.machine}{i.line ? `:${i.line}` : ""}{i.element.state ? ` · ${i.element.state}` : ""}{i.element.transition !== null ? ` · transition ${i.element.transition + 1}` : ""}{i.element.monitor !== null ? ` · monitor ${i.element.monitor + 1}` : ""}</span> {i.message}
              </div>
            ))}
          </div>
          <div className="skill-live" data-testid="skill-live">
            <div className="section-head">Live {running ? "" : <span className="muted">(start the run to see the FSMs move)</span>}</div>
            <div className="skill-buttons">
              {(readOnly ? allButtons : buttons.length ? buttons : allButtons).map((e) => <button key={e} className="small" onClick={() => send(e)} data-testid={`skill-event-button-${e}`} title={`send the external event ${e} to the skills`}>⚡ {e}</button>)}
              {!buttons.length && !allButtons.length && <span className="muted">no state listens for an event now</span>}
            </div>
            <SkillTimeline live={live} />
            <div className="skill-event-log" data-testid="skill-event-log">
              {live.events.slice(-40).reverse().map((e) => <div key={e.seq}><span className="muted">{e.t.toFixed(2)} s</span> {e.name} <span className="muted">{e.source}</span></div>)}
            </div>
          </div>
        </div>
      </section>
      <aside className="inspector skill-inspector">
        {machine && <SkillInspector machine={machine} selection={selection} catalogue={catalogue} events={knownEvents} edit={edit} select={select} readOnly={readOnly} />}
        {machine && !readOnly && selection.kind === "machine" && statesIn(machine, scope).length === 0 && <div className="hint">This FSM has no states yet: “+ state” adds one.</div>}
      </aside>
    </div>
  );
}
