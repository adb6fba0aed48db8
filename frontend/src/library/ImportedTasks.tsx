// The imported tasks (the project's `tasks:` entries) in the scene tree: each expands,
// when the project is built, into VKC_NAME and CC_NAME from its package folder.
import type { StudioContext } from "../App";
import type { TaskEntry } from "./types";

/** The running CCs of the imported task ``name`` (from the live stream; CC_NAME before). */
export function importedCcs(ctx: StudioContext, name: string): string[] {
  const own = new Set(ctx.draft.constraint_controllers.map((c) => c.name));
  const streamed = Object.keys(ctx.live.hello?.tasks ?? {}).filter((n) => !own.has(n) && n.split(/_/).includes(name));
  return streamed.length ? streamed : [`CC_${name}`];
}

export function ImportedTasks({ ctx }: { ctx: StudioContext }) {
  const entries = (ctx.draft.tasks as TaskEntry[] | undefined) ?? [];
  if (!entries.length) return null;
  const runningNames = new Set(((ctx.running?.tasks as TaskEntry[] | undefined) ?? []).map((t) => t.name));
  const live = ctx.live.frame?.tasks ?? {};
  return (
    <ul className="imported-tasks">
      {entries.map((t) => (
        <li key={`pkg-${t.name}`} data-tree={`task:${t.name}`} title={`imported from ${t.package} (version ${t.version}); edit it in the Library`}>
          <span className="icon icon-package" />{t.name} (package {t.version}: {t.bind.o1} → {t.bind.o2})
          {!runningNames.has(t.name) && <span className="mark off" title="not in the running session: Configure">not running</span>}
          {importedCcs(ctx, t.name).some((c) => live[c]) && <span className="mark live" title="its CC is in the live stream">live</span>}
          <div className="muted">↳ VKC_{t.name}, {importedCcs(ctx, t.name).join(", ")}</div>
        </li>
      ))}
    </ul>
  );
}
