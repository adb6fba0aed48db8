// The studio's store: the project in its three versions kept apart — `saved` (project.yaml),
// `draft` (edited here, with undo/redo) and `running` (the session's project) with the
// values `tuned` live into the run — and the one way components follow the live stream and
// the run's state. Components read it through hooks (useSyncExternalStore); every change
// makes a new snapshot object, so React sees exactly what changed.
import { useCallback, useRef, useSyncExternalStore } from "react";
import type { ProjectSpec } from "./api";
import { diff, draftReducer, same, withTuned, LIVE_FIELDS, type Change, type DraftAction, type History } from "./draft";
import type { Frame, LiveClient } from "./live";

/** Per CC: the live fields whose running value differs from the draft's. */
export type Tuned = Record<string, Record<string, unknown>>;

export interface ProjectState {
  history: History;
  /** the edited project (history.present) */
  draft: ProjectSpec | null;
  saved: ProjectSpec | null;
  running: ProjectSpec | null;
  tuned: Tuned;
}

type Update<T> = T | ((old: T) => T);
const resolve = <T,>(update: Update<T>, old: T): T => (typeof update === "function" ? (update as (o: T) => T)(old) : update);

/** Live values of `run` that differ from `base` (the file, or the draft): they count as tuned. */
export function tunedBetween(base: ProjectSpec, run: ProjectSpec): Tuned {
  const tuned: Tuned = {};
  for (const cc of run.constraint_controllers) {
    const d = base.constraint_controllers.find((c) => c.name === cc.name);
    if (!d) continue;
    for (const f of LIVE_FIELDS) if (!same(cc[f], d[f])) (tuned[cc.name] ??= {})[f] = cc[f];
  }
  return tuned;
}

export class ProjectStore {
  private state: ProjectState = { history: { past: [], present: null, future: [] }, draft: null, saved: null, running: null, tuned: {} };
  private listeners = new Set<() => void>();

  subscribe = (fn: () => void): (() => void) => { this.listeners.add(fn); return () => { this.listeners.delete(fn); }; };
  snapshot = (): ProjectState => this.state;

  private set(change: Partial<ProjectState>): void {
    const next = { ...this.state, ...change };
    next.draft = next.history.present;
    this.state = next;
    this.listeners.forEach((fn) => fn());
  }

  /** Open a project: the draft starts from the file (or the run when there is none); live
   * fields where the run differs from it count as tuned. */
  open(saved: ProjectSpec | null, running: ProjectSpec): void {
    const base = saved ?? running;
    this.set({ saved, running, history: draftReducer(this.state.history, { type: "load", spec: base }), tuned: tunedBetween(base, running) });
  }

  /** An edit, undo or redo of the draft (see draftReducer). */
  dispatch(action: DraftAction): void {
    const history = draftReducer(this.state.history, action);
    if (history !== this.state.history) this.set({ history });
  }

  setSaved(saved: ProjectSpec | null): void { this.set({ saved }); }

  /** The session's project; an equal one keeps the old object (nothing re-renders). */
  setRunning(update: Update<ProjectSpec | null>): void {
    const next = resolve(update, this.state.running);
    if (next === this.state.running || (next && this.state.running && same(next, this.state.running))) return;
    this.set({ running: next });
  }

  setTuned(update: Update<Tuned>): void {
    const tuned = resolve(update, this.state.tuned);
    if (tuned !== this.state.tuned) this.set({ tuned });
  }

  /** A live edit of CC `name` took effect (`spec` as the session now has it): the running
   * project follows, and each patched live field is tuned unless it equals the draft's. */
  liveEdited(name: string, spec: ProjectSpec["constraint_controllers"][number], patched: string[]): void {
    const { running, draft, tuned } = this.state;
    const d = draft?.constraint_controllers.find((c) => c.name === name);
    const entry = { ...(tuned[name] ?? {}) };
    for (const f of LIVE_FIELDS) {
      if (!patched.includes(f)) continue;
      if (d && same(spec[f], d[f])) delete entry[f]; else entry[f] = spec[f];
    }
    const next = { ...tuned, [name]: entry };
    if (!Object.keys(entry).length) delete next[name];
    this.set({
      running: running && { ...running, constraint_controllers: running.constraint_controllers.map((c) => (c.name === name ? spec : c)) },
      tuned: next,
    });
  }

  /** A CC renamed in the session: its tuned values go with it. */
  renameTuned(from: string, to: string): void {
    this.setTuned((t) => { if (!t[from]) return t; const n = { ...t, [to]: t[from] }; delete n[from]; return n; });
  }

  /** The tuned values of `name` were written into the draft (and saved). */
  dropTuned(name: string): void {
    this.setTuned((t) => { if (!t[name]) return t; const n = { ...t }; delete n[name]; return n; });
  }
}

/** Derived views of the three versions (memoised on the snapshot). */
export interface ProjectViews extends ProjectState {
  /** what differs between the file and the draft */
  unsaved: Change[];
  /** the project Start would apply: the draft with the tuned values */
  applied: ProjectSpec | null;
  /** the session runs something else than `applied` */
  runDiffers: boolean;
  tunedCount: number;
}

export function views(state: ProjectState): ProjectViews {
  const { draft, saved, running, tuned } = state;
  const unsaved = draft && saved ? diff(saved, draft) : [];
  const applied = draft && running ? withTuned(draft, tuned) : null;
  return {
    ...state, unsaved, applied,
    runDiffers: Boolean(applied && running && !same(applied, running)),
    tunedCount: Object.values(tuned).reduce((n, t) => n + Object.keys(t).length, 0),
  };
}

/** The studio's one project store. */
export const projectStore = new ProjectStore();

/** The project's versions and their derived views; re-renders on every store change. */
export function useProject(store: ProjectStore = projectStore): ProjectViews {
  const state = useSyncExternalStore(store.subscribe, store.snapshot);
  const memo = useRef<{ state: ProjectState; views: ProjectViews } | null>(null);
  if (!memo.current || memo.current.state !== state) memo.current = { state, views: views(state) };
  return memo.current.views;
}

/** Re-render on every live frame (the one subscription rule for components). */
export function useLive(live: LiveClient): number {
  const version = useRef(0);
  const subscribe = useCallback((fn: () => void) => live.subscribe(() => { version.current += 1; fn(); }), [live]);
  return useSyncExternalStore(subscribe, () => version.current);
}

/** The run's state as the stream says ("connecting" before the first frame). */
export function runState(frame: Frame | null): string { return frame?.state ?? "connecting"; }

/** A run is under way (running or paused): the session has begun executing. */
export function runUnderWay(frame: Frame | null): boolean {
  return frame?.state === "running" || frame?.state === "paused";
}

/** The time [s] a replay shows (null: live). The Replay panel sets it; the live plots draw
 * it as a cursor line, so a recording scrubbed to t shows t in every plot. */
class ReplayTime {
  private value: number | null = null;
  private listeners = new Set<() => void>();
  subscribe = (fn: () => void): (() => void) => { this.listeners.add(fn); return () => { this.listeners.delete(fn); }; };
  get = (): number | null => this.value;
  set(value: number | null): void {
    if (value === this.value) return;
    this.value = value;
    this.listeners.forEach((fn) => fn());
  }
}
export const replayTime = new ReplayTime();

export function useReplayTime(): number | null { return useSyncExternalStore(replayTime.subscribe, replayTime.get); }
