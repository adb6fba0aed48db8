// The edited draft with undo/redo; the saved project and the running one live beside it.
import type { ProjectSpec } from "./api";

export interface History {
  past: ProjectSpec[]; present: ProjectSpec | null; future: ProjectSpec[];
  /** the merge key of the last edit and when it was made [ms]: edits with the same key in
   * quick succession (the poses of one gizmo drag) make one undo step */
  lastMerge?: { key: string; at: number } | null;
}

/** Edits with the same merge key less than this apart [ms] are one undo step. */
export const MERGE_WINDOW_MS = 2500;

export type DraftAction =
  | { type: "load"; spec: ProjectSpec }
  | { type: "edit"; change: (spec: ProjectSpec) => ProjectSpec; merge?: string; at?: number }
  | { type: "normalize"; spec: ProjectSpec }
  | { type: "undo" }
  | { type: "redo" };

export function clone<T>(value: T): T { return JSON.parse(JSON.stringify(value)) as T; }

export function draftReducer(state: History, action: DraftAction): History {
  switch (action.type) {
    case "load": return { past: [], present: clone(action.spec), future: [] };
    case "edit": {
      if (!state.present) return state;
      const next = action.change(clone(state.present));
      if (same(next, state.present)) return state;
      const at = action.at ?? Date.now();
      const merge = action.merge ? { key: action.merge, at } : null;
      if (merge && state.lastMerge && state.lastMerge.key === merge.key && at - state.lastMerge.at < MERGE_WINDOW_MS && state.past.length) {
        return { past: state.past, present: next, future: [], lastMerge: merge }; // the same drag: one undo step
      }
      return { past: [...state.past.slice(-99), state.present], present: next, future: [], lastMerge: merge };
    }
    case "normalize": return { ...state, present: clone(action.spec) }; // same meaning, defaults filled in
    case "undo": {
      if (!state.past.length || !state.present) return state;
      return { past: state.past.slice(0, -1), present: state.past[state.past.length - 1], future: [state.present, ...state.future], lastMerge: null };
    }
    case "redo": {
      if (!state.future.length || !state.present) return state;
      return { past: [...state.past, state.present], present: state.future[0], future: state.future.slice(1), lastMerge: null };
    }
  }
}

/** Canonical JSON: keys sorted, nulls and empty defaults dropped (so spec ≈ spec round-tripped). */
export function canonical(value: unknown): unknown {
  if (Array.isArray(value)) return value.map(canonical);
  if (value && typeof value === "object") {
    const out: Record<string, unknown> = {};
    for (const key of Object.keys(value).sort()) {
      const v = (value as Record<string, unknown>)[key];
      if (v === null || v === undefined) continue;
      out[key] = canonical(v);
    }
    return out;
  }
  return value;
}

export function same(a: unknown, b: unknown): boolean {
  return JSON.stringify(canonical(a)) === JSON.stringify(canonical(b));
}

export interface Change { path: string; before: string; after: string }

function show(v: unknown): string { return v === undefined ? "—" : JSON.stringify(v); }

/** What differs between two projects, path by path (lists of named items by name). */
export function diff(before: unknown, after: unknown, path = ""): Change[] {
  const a = canonical(before), b = canonical(after);
  if (JSON.stringify(a) === JSON.stringify(b)) return [];
  const named = (x: unknown) => Array.isArray(x) && x.every((i) => i && typeof i === "object" && "name" in (i as object));
  if (named(a) && named(b)) {
    const out: Change[] = [];
    const ma = new Map((a as { name: string }[]).map((i) => [i.name, i]));
    const mb = new Map((b as { name: string }[]).map((i) => [i.name, i]));
    for (const [name, item] of ma) {
      if (!mb.has(name)) out.push({ path: `${path}[${name}]`, before: "present", after: "removed" });
      else out.push(...diff(item, mb.get(name), `${path}[${name}]`));
    }
    for (const [name, item] of mb) if (!ma.has(name)) out.push({ path: `${path}[${name}]`, before: "—", after: `added ${show(item)}` });
    return out;
  }
  if (a && b && typeof a === "object" && typeof b === "object" && !Array.isArray(a) && !Array.isArray(b)) {
    const keys = new Set([...Object.keys(a), ...Object.keys(b)]);
    const out: Change[] = [];
    for (const k of keys) out.push(...diff((a as Record<string, unknown>)[k], (b as Record<string, unknown>)[k], path ? `${path}.${k}` : k));
    return out;
  }
  return [{ path, before: show(a), after: show(b) }];
}

/** Fields a live edit changes without rebuilding the application. */
export const LIVE_FIELDS = ["kp", "weights", "active"] as const;

/** The project to apply to the session: the draft, keeping live-tuned values of CCs. */
export function withTuned(draft: ProjectSpec, tuned: Record<string, Partial<Record<string, unknown>>>): ProjectSpec {
  const out = clone(draft);
  for (const cc of out.constraint_controllers) {
    const t = tuned[cc.name];
    if (t) Object.assign(cc, t);
  }
  return out;
}

/** Poses moved in the running session since `base` (gizmo drags in the 3D view, typed
 * offsets): object frames' offsets, objects' and robots' bases. `apply` copies them into a
 * draft (elements renamed or re-attached in the draft are left alone); `key` names them. */
export function movedInRun(base: ProjectSpec, run: ProjectSpec): { key: string; apply: (draft: ProjectSpec) => ProjectSpec } | null {
  const moved: { list: "object_frames" | "objects" | "robots"; name: string; field: "offset" | "base"; value: unknown; anchor: string }[] = [];
  for (const f of run.object_frames) {
    const b = base.object_frames.find((x) => x.name === f.name);
    if (b && b.body === f.body && b.segment === f.segment && !same(b.offset ?? {}, f.offset ?? {})) moved.push({ list: "object_frames", name: f.name, field: "offset", value: f.offset, anchor: `${f.body}.${f.segment}` });
  }
  for (const list of ["objects", "robots"] as const) {
    for (const o of run[list]) {
      const b = (base[list] as { name: string; model: string; base?: unknown }[]).find((x) => x.name === o.name);
      if (b && b.model === o.model && !same(b.base ?? {}, o.base ?? {})) moved.push({ list, name: o.name, field: "base", value: o.base, anchor: o.model });
    }
  }
  if (!moved.length) return null;
  return {
    key: `3d:${moved.map((m) => m.name).sort().join(",")}`,
    apply: (draft) => {
      for (const m of moved) {
        const item = (draft[m.list] as Record<string, unknown>[]).find((x) => x.name === m.name);
        if (!item) continue;
        const anchor = m.list === "object_frames" ? `${item.body}.${item.segment}` : item.model;
        if (anchor === m.anchor) item[m.field] = clone(m.value);
      }
      return draft;
    },
  };
}
