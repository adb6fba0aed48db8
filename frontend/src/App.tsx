// The studio: toolbar, scene tree, 3D view, inspector, plots and log, status bar.
// Three projects are kept apart in the store (store.ts): `saved` (the file), `draft` (edited
// here, undoable) and `running` (the session's project, with values live-tuned into it).
import { useCallback, useEffect, useRef, useState } from "react";
import { api, ApiError, errorPlace, liveUrl, tokenQuery, type BodyInfo, type Catalog, type CcSpec, type ProjectSpec, type RunStatus } from "./api";
import { LiveClient } from "./live";
import { same, withTuned, clone, movedInRun, type Change } from "./draft";
import { projectStore, runState, useLive, useProject, type Tuned } from "./store";
import { ProjectDialog, type ProjectDialogMode } from "./ProjectDialog";
import { SaveDialog } from "./SaveDialog";
import { Plot, taskPlots, type PlotSpec } from "./plots";
import { Inspector, type Selection } from "./Inspector";
import { AddDialog, type AddKind } from "./AddDialog";
import type { SchemaNode } from "./forms";
import { SAVE_SKILLS_EVENT, WORKSPACES } from "./workspaces";
import { BesidePanel, BesideToggle, ViewerHost, ViewerSlot } from "./view/ViewerFrame";
import { useViewLayout } from "./view/layout";
import { ReplayPanel } from "./replay/ReplayPanel";
import { SkillTimeline } from "./skills/Timeline";
import { SkillsOffBanner } from "./skills/SkillsOffBanner";
import { GlossaryPanel, Term, openGlossary } from "./glossary";
import { ImportedTasks } from "./library/ImportedTasks";
import { ReachResult } from "./StartPose";
import { resumeTutorial } from "./teaching/tutorials";

export interface LogEntry { id: number; time: string; level: "info" | "error" | "event"; text: string }
export type { Tuned } from "./store";

export interface StudioContext {
  draft: ProjectSpec; saved: ProjectSpec | null; running: ProjectSpec | null; schema: SchemaNode | null;
  bodies: Record<string, BodyInfo>; catalog: Catalog | null; live: LiveClient; tuned: Tuned;
  /** change the draft (one undo step; edits with the same `merge` key in quick succession,
   * e.g. one slider drag, make one step) */
  edit: (change: (spec: ProjectSpec) => ProjectSpec, what: string, merge?: string) => void;
  patchTask: (name: string, patch: Record<string, unknown>) => Promise<void>;
  saveAsDefault: (name: string) => Promise<void>;
  log: (level: LogEntry["level"], text: string) => void;
  validate: (spec: ProjectSpec) => Promise<string[]>;
  /** re-read the saved file and the session's project after the back end changed both (a task package import) */
  reloadSaved: () => Promise<void>;
  /** re-read the session's project (after a live edit) */
  refreshRunning: () => Promise<ProjectSpec>;
  /** rename an object frame, VKC or CC in the running session: the run goes on, plots follow */
  renameLive: (kind: "frame" | "vkc" | "cc", from: string, to: string) => Promise<void>;
  /** the links an object frame can attach to on body `body` of the draft: the running
   * body's, else read from its model (GET /api/studio/links; undefined while loading) */
  segmentsOf: (body: string) => string[] | undefined;
  /** a body's model: links, and a robot's joints with limits and home (running, else read
   * from the model; undefined while loading) */
  modelOf: (body: string) => ModelInfo | undefined;
  /** the reachability check of a draft's start pose (POST /api/studio/reach) */
  checkReach: (spec: ProjectSpec) => Promise<ReachReport>;
  /** the Open… dialog (with a project chosen) or the New… dialog */
  openProject: (mode: ProjectDialogMode, choice?: string) => void;
}

export interface ModelInfo { links: string[]; joints: string[]; lower: (number | null)[]; upper: (number | null)[]; home: number[] }
export interface ReachReport {
  reachable: boolean; seconds: number; tolerance: Record<string, number>; outside_limits: string[];
  tasks: { name: string; active: boolean; start: Record<string, number>; end: Record<string, number>; reached: boolean }[];
}

let logId = 0;
const live = new LiveClient(liveUrl(30));

const store = projectStore;
const setRunning = store.setRunning.bind(store);
const setSaved = store.setSaved.bind(store);
const setTuned = store.setTuned.bind(store);
const dispatch = store.dispatch.bind(store);

export function App() {
  const { history, draft, saved, running, tuned, unsaved, runDiffers, tunedCount } = useProject(store);
  const [schema, setSchema] = useState<SchemaNode | null>(null);
  const [bodies, setBodies] = useState<Record<string, BodyInfo>>({});
  const [catalog, setCatalog] = useState<Catalog | null>(null);
  const [modelLinks, setModelLinks] = useState<Record<string, ModelInfo>>({});
  const linksAsked = useRef(new Set<string>());
  const [selection, setSelection] = useState<Selection | null>(null);
  const [adding, setAdding] = useState<AddKind | null>(null);
  const [saving, setSaving] = useState<Change[] | null>(null);
  const [projectDialog, setProjectDialog] = useState<ProjectDialogMode | null>(null);
  const [projectChoice, setProjectChoice] = useState<string | undefined>(undefined);
  const openProject = useCallback((mode: ProjectDialogMode, choice?: string) => { setProjectChoice(choice); setProjectDialog(mode); }, []);
  // a tutorial under way goes on after a reload, in every workspace
  useEffect(() => { resumeTutorial(live); }, []);
  const [switchingTo, setSwitchingTo] = useState<string | null>(null);
  const leaving = useRef(false);
  const [logs, setLogs] = useState<LogEntry[]>([]);
  const [busy, setBusy] = useState<string | null>(null);
  const [banner, setBanner] = useState<string | null>(null);
  const [paused, setPaused] = useState(false);
  const [bottomTab, setBottomTab] = useState<string>("plots");
  const { layout, toggleBeside, setBesideWidth } = useViewLayout();
  const [plotTask, setPlotTask] = useState<string>("");
  const [loadError, setLoadError] = useState<string | null>(null);
  const [workspace, setWorkspace] = useState<string>(() => window.location.hash.replace(/^#/, "") || "design");
  useEffect(() => {
    const onHash = () => setWorkspace(window.location.hash.replace(/^#/, "") || "design");
    window.addEventListener("hashchange", onHash);
    return () => window.removeEventListener("hashchange", onHash);
  }, []);
  const showWorkspace = (id: string) => { window.location.hash = id === "design" ? "" : id; setWorkspace(id); };
  useLive(live);
  const frame = live.frame;

  const log = useCallback((level: LogEntry["level"], text: string) => {
    const entry = { id: ++logId, time: new Date().toLocaleTimeString(), level, text };
    setLogs((l) => [...l.slice(-300), entry]);
  }, []);
  const fail = useCallback((what: string, error: unknown) => {
    const text = error instanceof ApiError ? `${what}: ${error.message}${errorPlace(error)}` : `${what}: ${String(error)}`;
    log("error", text); setBanner(text);
  }, [log]);

  const refreshRunning = useCallback(async () => {
    const [spec, b] = await Promise.all([api<ProjectSpec>("GET", "/api/project"), api<Record<string, BodyInfo>>("GET", "/api/studio/bodies")]);
    setRunning(spec); setBodies(b); return spec;
  }, []);
  const reloadSaved = useCallback(async () => {
    setSaved(await api<ProjectSpec>("GET", "/api/studio/saved")); await refreshRunning();
  }, [refreshRunning]);

  useEffect(() => {
    (async () => {
      try {
        const [s, sc, cat] = await Promise.all([
          api<ProjectSpec>("GET", "/api/studio/saved").catch(() => null),
          api<SchemaNode>("GET", "/api/project/schema"), api<Catalog>("GET", "/api/studio/catalog"),
        ]);
        const run = await refreshRunning();
        setSchema(sc); setCatalog(cat);
        // the draft starts from the file; live fields where the run differs count as tuned
        store.open(s, run);
        log("info", `opened project ${run.name}`);
      } catch (e) { setLoadError(e instanceof Error ? e.message : String(e)); }
    })();
  }, [refreshRunning, log]);

  // the session's project changes behind the draft too (gizmo drags in the 3D view, other
  // clients): poll it, cheaply, so "run differs" and the inspector's live values are true
  useEffect(() => {
    const timer = window.setInterval(() => {
      api<ProjectSpec>("GET", "/api/project").then((spec) => setRunning(spec)).catch(() => undefined);
    }, 2000);
    return () => window.clearInterval(timer);
  }, []);

  // events of the session into the log
  const seenEvents = useRef(-1);
  useEffect(() => {
    for (const e of live.events) if (e.seq > seenEvents.current) { seenEvents.current = e.seq; log("event", `event ${e.name} at t = ${e.t.toFixed(2)} s (${e.source})`); }
  });
  const lastFault = useRef<string | null>(null);
  useEffect(() => {
    const msg = frame?.error ? `${frame.error.kind}: ${frame.error.message} (tick ${frame.error.tick})` : null;
    if (msg && msg !== lastFault.current) { log("error", `engine fault: ${msg}. Reset to run again.`); setBanner(`Engine fault: ${msg}. Press Reset to rebuild and run again.`); }
    lastFault.current = msg;
  });


  useEffect(() => {
    const warn = (e: BeforeUnloadEvent) => { if (unsaved.length && !leaving.current) { e.preventDefault(); e.returnValue = ""; } };
    window.addEventListener("beforeunload", warn);
    return () => window.removeEventListener("beforeunload", warn);
  }, [unsaved.length]);
  useEffect(() => { document.title = `${unsaved.length ? "● " : ""}${draft?.name ?? "iTaSC Studio"} — iTaSC Studio`; }, [unsaved.length, draft?.name]);

  const lastEditLog = useRef<string | null>(null);
  const edit = useCallback((change: (spec: ProjectSpec) => ProjectSpec, what: string, merge?: string) => {
    dispatch({ type: "edit", change, merge });
    if (!merge || lastEditLog.current !== merge) log("info", `draft: ${what}`); // one line per drag
    lastEditLog.current = merge ?? null;
  }, [log]);

  // the session's poses follow the 3D view's gizmos (and other clients): re-read the project
  // when the stream says the scene changed, and copy moved poses into the draft (one undo
  // step per drag: the draft reducer merges edits of the same elements in quick succession)
  const sceneVersion = live.hello?.scene_version;
  useEffect(() => {
    if (sceneVersion === undefined) return;
    const timer = window.setTimeout(() => {
      api<ProjectSpec>("GET", "/api/project").then((spec) => setRunning(spec)).catch(() => undefined);
    }, 150);
    return () => window.clearTimeout(timer);
  }, [sceneVersion]);
  const syncBase = useRef<ProjectSpec | null>(null);
  useEffect(() => {
    if (!running) return;
    const base = syncBase.current;
    syncBase.current = running;
    if (!base || base === running) return;
    const moved = movedInRun(base, running);
    if (moved) { dispatch({ type: "edit", change: moved.apply, merge: moved.key }); }
  }, [running]);
  const renameLive = useCallback(async (kind: "frame" | "vkc" | "cc", from: string, to: string) => {
    const resource = { frame: "object_frames", vkc: "vkcs", cc: "tasks" }[kind];
    if (kind === "cc") live.renameTask(from, to);
    try {
      const spec = await api<ProjectSpec>("POST", "/api/studio/rename", { resource, from, to });
      syncBase.current = spec; setRunning(spec);
      if (kind === "cc") {
        store.renameTuned(from, to);
        setPlotTask((p) => (p === from ? to : p));
      }
      log("info", `renamed ${from} → ${to} in the running session (the run goes on)`);
    } catch (e) { if (kind === "cc") live.renameTask(to, from); fail(`rename of ${from}`, e); }
  }, [log, fail]);

  const configure = useCallback(async (): Promise<boolean> => {
    if (!draft) return false;
    setBusy("applying the draft to the session…");
    try {
      const spec = await api<ProjectSpec>("PUT", "/api/project", withTuned(draft, tuned));
      setRunning(spec); setBodies(await api<Record<string, BodyInfo>>("GET", "/api/studio/bodies"));
      // the draft as the back end reads it (defaults filled in), live-tuned values left out
      const normal = clone(spec);
      for (const cc of normal.constraint_controllers) {
        const d = draft.constraint_controllers.find((c) => c.name === cc.name);
        if (d && tuned[cc.name]) for (const f of Object.keys(tuned[cc.name])) (cc as Record<string, unknown>)[f] = d[f];
      }
      normal.robots = normal.robots.map((r) => ({ ...r, q: draft.robots.find((x) => x.name === r.name)?.q ?? r.q }));
      dispatch({ type: "normalize", spec: normal });
      log("info", "session configured from the draft"); setBanner(null); return true;
    } catch (e) { fail("configure", e); return false; } finally { setBusy(null); }
  }, [draft, tuned, log, fail]);

  const checkReach = useCallback((spec: ProjectSpec) => api<ReachReport>("POST", "/api/studio/reach", { project: spec }), []);
  const [reachWarning, setReachWarning] = useState<ReachReport | null>(null);
  const run = useCallback(async (action: string, force = false) => {
    try {
      // a start pose changed in the draft is checked first: Start from an unreachable pose asks
      const poseChanged = Boolean(draft && running && draft.robots.some((r) => !same(r.q ?? null, running.robots.find((x) => x.name === r.name)?.q ?? null)));
      if (action === "start" && runDiffers && poseChanged && !force && draft) {
        setBusy("checking the start pose…");
        const report = await checkReach(withTuned(draft, tuned)).finally(() => setBusy(null));
        if (!report.reachable) { setReachWarning(report); log("info", "start pose: not every task reaches its target (asked before starting)"); return; }
        log("info", "start pose: every task reaches its target");
      }
      if (action === "start" && runDiffers && !(await configure())) return;
      // Configure keeps the robots where they are: a new start pose takes effect from t = 0
      // (Reset rebuilds from the session's project), when the run has not begun yet
      if (action === "start" && poseChanged && (live.frame?.t ?? 0) === 0) await api<RunStatus>("POST", "/api/run/reset");
      const body = action === "step" ? { count: 10 } : undefined;
      const status = await api<RunStatus>("POST", `/api/run/${action}`, body);
      log("info", `${action}: session ${status.state} at t = ${status.time.toFixed(2)} s`);
      if (action === "reset") { setBanner(null); await refreshRunning(); }
    } catch (e) { fail(action, e); }
  }, [runDiffers, configure, log, fail, refreshRunning, draft, running, tuned, checkReach]);

  const doSave = useCallback(async () => {
    if (!draft) return;
    try {
      await api("POST", "/api/studio/save", { project: draft });
      setSaved(clone(draft)); setSaving(null); log("info", "saved project.yaml");
    } catch (e) { fail("save", e); }
  }, [draft, log, fail]);

  const patchTask = useCallback(async (name: string, patch: Record<string, unknown>) => {
    try {
      const view = await api<{ spec: CcSpec }>("PATCH", `/api/tasks/${encodeURIComponent(name)}`, patch);
      store.liveEdited(name, view.spec, Object.keys(patch));
    } catch (e) { fail(`live edit of ${name}`, e); throw e; }
  }, [fail]);

  const saveAsDefault = useCallback(async (name: string) => {
    if (!draft) return;
    const values = tuned[name]; if (!values) return;
    const next = clone(draft);
    const cc = next.constraint_controllers.find((c) => c.name === name); if (!cc) return;
    Object.assign(cc, values);
    dispatch({ type: "edit", change: () => next });
    store.dropTuned(name);
    try { await api("POST", "/api/studio/save", { project: next }); setSaved(clone(next)); log("info", `${name}: live values saved as the project's defaults`); }
    catch (e) { fail("save as default", e); }
  }, [draft, tuned, log, fail]);

  const modelOf = useCallback((body: string): ModelInfo | undefined => {
    const inRun = bodies[body];
    const robot = draft?.robots.find((r) => r.name === body), object = draft?.objects.find((o) => o.name === body);
    const model = robot?.model ?? object?.model;
    const runningModel = running?.robots.find((r) => r.name === body)?.model ?? running?.objects.find((o) => o.name === body)?.model;
    if (inRun && runningModel === model) return { links: inRun.segments, joints: inRun.joints.map((j) => j.slice(body.length + 1)), lower: inRun.lower ?? [], upper: inRun.upper ?? [], home: inRun.home ?? [] };
    if (!model) return undefined;
    const key = `${robot ? "robot" : "object"}:${model}`;
    if (!linksAsked.current.has(key)) { // asked once per model; called while rendering: fetch after it
      linksAsked.current.add(key);
      window.setTimeout(() => {
        api<ModelInfo>("GET", `/api/studio/links?kind=${robot ? "robot" : "object"}&model=${encodeURIComponent(model)}`)
          .then((r) => setModelLinks((m) => ({ ...m, [key]: r })))
          .catch((e) => { setModelLinks((m) => ({ ...m, [key]: { links: [], joints: [], lower: [], upper: [], home: [] } })); log("error", `links of ${body}: ${e instanceof Error ? e.message : String(e)}`); });
      }, 0);
    }
    return modelLinks[key];
  }, [bodies, draft, running, modelLinks, log]);
  const segmentsOf = useCallback((body: string) => modelOf(body)?.links, [modelOf]);

  const validate = useCallback(async (spec: ProjectSpec) => {
    const v = await api<{ valid: boolean; errors: string[] }>("POST", "/api/project/validate", spec);
    return v.errors;
  }, []);

  useEffect(() => {
    const key = (e: KeyboardEvent) => {
      const mod = e.ctrlKey || e.metaKey;
      if (!mod) return;
      const k = e.key.toLowerCase();
      if (k === "s") {
        e.preventDefault();
        // in the Skills workspace Ctrl+S saves the skill files; elsewhere the project
        if (workspace === "skills") window.dispatchEvent(new CustomEvent(SAVE_SKILLS_EVENT));
        else setSaving(unsaved);
      }
      else if (k === "z" && !e.shiftKey && !(e.target instanceof HTMLInputElement)) { e.preventDefault(); dispatch({ type: "undo" }); }
      else if ((k === "z" && e.shiftKey) || k === "y") { if (!(e.target instanceof HTMLInputElement)) { e.preventDefault(); dispatch({ type: "redo" }); } }
    };
    window.addEventListener("keydown", key);
    return () => window.removeEventListener("keydown", key);
  }, [unsaved, workspace]);

  if (loadError) return <div className="fatal">The studio could not load the project: {loadError}</div>;
  if (!draft) return <div className="fatal">Loading the project…</div>;

  const ctx: StudioContext = { draft, saved, running, schema, bodies, catalog, live, tuned, edit, patchTask, saveAsDefault, log, validate, reloadSaved, refreshRunning, renameLive, segmentsOf, modelOf, checkReach, openProject };
  const state = runState(frame);
  const tasksInRun = live.hello ? Object.keys(live.hello.tasks) : [];
  const shownTask = plotTask && tasksInRun.includes(plotTask) ? plotTask : selection?.kind === "cc" && tasksInRun.includes(selection.name) ? selection.name : tasksInRun[0] ?? "";
  const plots: PlotSpec[] = shownTask ? taskPlots(live, shownTask, live.hello?.tasks[shownTask] ?? [], live.hello?.units?.[shownTask]) : [];
  const joints = live.hello?.joints ?? [];
  const jointUnits = live.hello?.joint_units ?? [];
  const limits = Object.values(bodies).flatMap((b) => b.velocity_limits);
  const vmax = Math.max(0, ...limits.filter((v, i): v is number => v !== null && (jointUnits[i] ?? "rad") === "rad"));
  plots.push({ id: "qdot", title: "joint velocities (limits dotted)", unit: "rad/s", series: joints.map((j, i) => ({ label: j.split(".").pop() ?? j, col: `j${i}`, unit: `${jointUnits[i] ?? "rad"}/s` })), source: () => live.qdot, constants: vmax ? [{ label: "+limit", value: vmax }, { label: "−limit", value: -vmax }] : [] });
  const stats = frame?.stats;

  return (
    <div className="studio">
      <header className="toolbar">
        <span className="brand">iTaSC Studio</span>
        <span className="project" data-testid="project-name">{draft.name}{unsaved.length ? <span className="dirty" title={`${unsaved.length} unsaved change(s)`} data-testid="unsaved"> ●</span> : null}</span>
        <div className="group">
          <button onClick={() => dispatch({ type: "undo" })} disabled={!history.past.length} title="Undo (Ctrl+Z)">↶ Undo</button>
          <button onClick={() => dispatch({ type: "redo" })} disabled={!history.future.length} title="Redo (Ctrl+Shift+Z)">↷ Redo</button>
          <button onClick={() => setProjectDialog("open")} title="Open another project of the projects folder" data-testid="open-project">Open…</button>
          <button onClick={() => setProjectDialog("new")} title="Create a new project and open it" data-testid="new-project">New…</button>
          <button onClick={() => setSaving(unsaved)} title="Save the draft to project.yaml (Ctrl+S)" data-testid="save">Save</button>
        </div>
        <div className="group">
          <button onClick={configure} className={runDiffers ? "attention" : ""} title="Build the session from the draft (configure)" data-testid="configure">⚙ Configure</button>
          <button onClick={() => run("start")} data-testid="start" disabled={state === "running"}>▶ Start</button>
          <button onClick={() => run("pause")} data-testid="pause" disabled={state !== "running"}>❚❚ Pause</button>
          <button onClick={() => run("step")} data-testid="step" title="10 ticks">▸| Step</button>
          <button onClick={() => run("stop")} data-testid="stop">■ Stop</button>
          <button onClick={() => run("reset")} data-testid="reset" title="Rebuild from the session's project: time 0">⟲ Reset</button>
        </div>
        <div className="group workspaces" role="tablist" aria-label="workspaces">
          <button role="tab" className={workspace === "design" ? "active" : ""} aria-selected={workspace === "design"} onClick={() => showWorkspace("design")} data-testid="workspace-design" title="Robots, objects, object frames, VKCs, CCs and the solver, with the 3D view">Scene &amp; tasks</button>
          {WORKSPACES.map((w) => <button key={w.id} role="tab" className={workspace === w.id ? "active" : ""} aria-selected={workspace === w.id} onClick={() => showWorkspace(w.id)} data-testid={`workspace-${w.id}`} title={w.hint}>{w.title}</button>)}
          <button onClick={() => { setSelection(null); showWorkspace("design"); }} title="The start panel: example projects, guided tutorials, a new project" data-testid="open-start">Start here</button>
          <button onClick={() => openGlossary("scene")} title="The iTaSC terms" data-testid="open-glossary">Glossary</button>
        </div>
        <span className={`state state-${state}`} data-testid="state">{state}</span>
        <div className="versions" title="saved file / edited draft / running session">
          <span className={unsaved.length ? "warn" : "ok"}>file: {unsaved.length ? `${unsaved.length} unsaved change(s)` : "saved"}</span>
          <span className={runDiffers ? "warn" : "ok"} data-testid="run-differs">run: {runDiffers ? "differs from draft — Configure" : "= draft"}</span>
          <span className={tunedCount ? "live" : "ok"}>live-tuned: {tunedCount}</span>
        </div>
        {/* only when there is a run to take (it moved on, or things were moved in it): idle at t = 0 it would only drop the draft's edits */}
        {runDiffers && running && (state === "running" || state === "paused" || (frame?.t ?? 0) > 0) && <button className="small" data-testid="take-run" title="Make the draft what runs now (after moving things in the 3D view)" onClick={() => { edit(() => clone(running), "took the running project into the draft"); setTuned({}); }}>take run into draft</button>}
        {busy && <span className="busy">{busy}</span>}
      </header>
      {banner && <div className="banner" role="alert" data-testid="banner">{banner}<button className="small" onClick={() => setBanner(null)}>✕</button></div>}
      <SkillsOffBanner sceneVersion={sceneVersion} />
      {(() => {
        const other = WORKSPACES.find((w) => w.id === workspace);
        if (!other) return null;
        const Component = other.component;
        const beside = layout.beside.includes(other.id);
        return <main className={`main workspace-main${beside ? " with-view" : ""}`} data-testid={`workspace-${other.id}-view`}><Component ctx={ctx} />{beside && <BesidePanel width={layout.besideWidth} setWidth={setBesideWidth} />}<BesideToggle on={beside} toggle={() => toggleBeside(other.id)} /></main>;
      })()}
      {/* the design workspace stays mounted (the 3D view keeps its connection) and is hidden */}
      <main className="main" style={WORKSPACES.some((w) => w.id === workspace) ? { display: "none" } : undefined}>
        <SceneTree ctx={ctx} selection={selection} select={setSelection} add={setAdding} />
        <section className="viewport">
          <ViewerSlot name="design" />
        </section>
        <aside className="inspector">
          <Inspector ctx={ctx} selection={selection} select={setSelection} />
        </aside>
      </main>
      <section className="bottom">
        <div className="tabs">
          <button className={bottomTab === "plots" ? "active" : ""} onClick={() => setBottomTab("plots")} data-testid="plots-tab">Plots</button>
          <button className={bottomTab === "log" ? "active" : ""} onClick={() => setBottomTab("log")} data-testid="log-tab">Log ({logs.length})</button>
          <button className={bottomTab === "replay" ? "active" : ""} onClick={() => setBottomTab("replay")} data-testid="replay-tab" title="Scrub the recorded run: 3D view, plot and active states">Replay</button>
          {bottomTab === "plots" && <>
            <label className="inline">task <select value={shownTask} onChange={(e) => setPlotTask(e.target.value)} data-testid="plot-task">{tasksInRun.map((t) => <option key={t}>{t}</option>)}</select></label>
            <button className="small" onClick={() => setPaused(!paused)} data-testid="pause-plots">{paused ? "▶ resume plots" : "❚❚ pause plots"}</button>
            <span className="muted">drag to zoom, double-click to reset, click a legend entry to hide it</span>
          </>}
          <SkillTimeline live={live} compact />
        </div>
        {bottomTab === "replay" ? <ReplayPanel /> : bottomTab === "plots" ? (
          <div className="plots">{plots.map((p) => <Plot key={p.id} spec={p} paused={paused} />)}</div>
        ) : (
          <div className="log" data-testid="log">
            {logs.slice().reverse().map((l) => <div key={l.id} className={`log-${l.level}`}><span className="muted">{l.time}</span> {l.text}</div>)}
          </div>
        )}
      </section>
      <footer className="status" data-testid="status">
        <span>{live.connected ? "● live" : "○ reconnecting…"}</span>
        <span>t = {(frame?.t ?? 0).toFixed(2)} s</span>
        <span data-testid="tick-rate">tick rate {live.tickRate.toFixed(0)} / {live.hello?.rate_hz ?? running?.rate_hz ?? "?"} Hz</span>
        <span data-testid="missed" title="ticks of the control loop that started late or were skipped because the computer was busy (click for what it means)"><Term term="missed deadlines">missed deadlines</Term> {stats ? (stats.missed_fraction * 100).toFixed(2) : "0.00"} % ({stats?.late ?? 0} late, {stats?.skipped ?? 0} skipped, worst {(stats?.worst_lateness_ms ?? 0).toFixed(1)} ms)</span>
        <span>tick {(stats?.tick_mean_us ?? 0).toFixed(0)} µs mean</span>
        <span data-testid="fsm">FSM: {frame?.fsm.length ? frame.fsm.join(", ") : "—"}</span>
      </footer>
      <ViewerHost unloaded={switchingTo !== null} active={workspace === "design" || !WORKSPACES.some((w) => w.id === workspace) ? "design" : layout.beside.includes(workspace) ? "beside" : null} selection={selection} tokenQuery={tokenQuery} />
      <GlossaryPanel />
      {adding && <AddDialog kind={adding} ctx={ctx} close={() => setAdding(null)} select={setSelection} />}
      {saving && <SaveDialog draft={draft} changes={saving} tunedCount={tunedCount} cancel={() => setSaving(null)} save={doSave} />}
      {reachWarning && <div className="modal-bg" data-testid="reach-warning"><div className="modal"><h3>Start from this pose?</h3><ReachResult report={reachWarning} />
        <div className="buttons"><button onClick={() => setReachWarning(null)} data-testid="reach-cancel">Cancel</button><button className="primary" onClick={() => { setReachWarning(null); void run("start", true); }} data-testid="reach-start-anyway">Start anyway</button></div></div></div>}
      {projectDialog && <ProjectDialog mode={projectDialog} initial={projectChoice} unsaved={unsaved.length} close={() => setProjectDialog(null)} switching={setSwitchingTo} opened={(result) => {
        leaving.current = true;
        log("info", `opened project ${result.project.name}`);
        window.location.reload(); // saved, draft and run start anew from the new project
      }} />}
      {switchingTo && <div className="modal-bg switching" data-testid="switching"><div className="modal"><h3>Opening {switchingTo}…</h3><p className="muted">The server builds the project, then the studio reloads with it. The 3D view is set aside meanwhile.</p></div></div>}
    </div>
  );
}

function Marker({ ctx, list, name }: { ctx: StudioContext; list: "object_frames" | "virtual_kinematic_chains" | "constraint_controllers" | "robots" | "objects"; name: string }) {
  const find = (spec: ProjectSpec | null) => (spec?.[list] as { name: string }[] | undefined)?.find((i) => i.name === name);
  const d = find(ctx.draft), s = find(ctx.saved), r = find(ctx.running);
  const marks = [];
  if (!s) marks.push(<span key="n" className="mark new" title="new, not saved">new</span>);
  else if (!same(s, d)) marks.push(<span key="m" className="mark mod" title="changed, not saved">●</span>);
  if (!r) marks.push(<span key="r" className="mark off" title="not in the running session: Configure">not running</span>);
  if (list === "constraint_controllers" && ctx.tuned[name]) marks.push(<span key="l" className="mark live" title="live-tuned values in the session">live</span>);
  return <>{marks}</>;
}

function SceneTree({ ctx, selection, select, add }: { ctx: StudioContext; selection: Selection | null; select: (s: Selection) => void; add: (k: AddKind) => void }) {
  const { draft } = ctx;
  const item = (kind: Selection["kind"], name: string, list: Parameters<typeof Marker>[0]["list"] | null, label?: string) => (
    <li key={`${kind}-${name}`} className={selection?.kind === kind && selection.name === name ? "selected" : ""} onClick={(e) => { e.stopPropagation(); select({ kind, name }); }} data-tree={`${kind}:${name}`} title={label ?? name}>
      <span className={`icon icon-${kind}`} />{label ?? name} {list && <Marker ctx={ctx} list={list} name={name} />}
    </li>
  );
  return (
    <nav className="tree" data-testid="scene-tree">
      <div className="tree-head">Robots <button className="small" onClick={() => add("robot")} title="Add a robot">+</button></div>
      <ul>{draft.robots.map((r) => item("robot", r.name, "robots", `${r.name} (${r.model})`))}</ul>
      <div className="tree-head">Objects <button className="small" onClick={() => add("object")} title="Add an object">+</button></div>
      <ul>{draft.objects.map((o) => item("object", o.name, "objects", `${o.name} (${o.model})`))}</ul>
      <div className="tree-head"><Term term="object frame">Object frames</Term> <button className="small" onClick={() => add("frame")} data-testid="add-frame" title="Add an object frame">+</button></div>
      <ul>{draft.object_frames.map((f) => item("frame", f.name, "object_frames", `${f.name} — ${f.body}.${f.segment}`))}</ul>
      <div className="tree-head"><Term term="task">Tasks</Term> <span className="spacer" /><button className="small" onClick={() => add("vkc")} data-testid="add-vkc" title="Add a VKC">+ VKC</button><button className="small" onClick={() => add("cc")} data-testid="add-cc" title="Add a constraint-controller">+ CC</button></div>
      <ul>
        {draft.virtual_kinematic_chains.map((v) => (
          <li key={`v-${v.name}`} className="group-item">
            <ul>{[item("vkc", v.name, "virtual_kinematic_chains", `${v.name} (${v.chain ?? "cartesian"}: ${v.o1} → ${v.o2})`),
              ...draft.constraint_controllers.filter((c) => c.vkc === v.name).map((c) => item("cc", c.name, "constraint_controllers", `↳ ${c.name} (priority ${c.priority ?? 1})`))]}</ul>
          </li>
        ))}
        {draft.constraint_controllers.filter((c) => !c.vkc).map((c) => item("cc", c.name, "constraint_controllers", `${c.name} (joints, priority ${c.priority ?? 1})`))}
      </ul>
      <ImportedTasks ctx={ctx} />
      <div className="tree-head"><Term term="solver">Solver</Term></div>
      <ul>{item("solver", draft.solver.name, null, `${draft.solver.name} (${draft.solver.type ?? "wdls"})`)}</ul>
    </nav>
  );
}
