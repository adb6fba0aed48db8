// Import a task package: name the task, bind each role to an object frame (o1, o2) or the
// robot (robot) of the running project, set its parameters (a form from the package's JSON Schema), see what will be
// added (a dry run on the back end, POST /api/packages/check), then import
// (POST /api/packages/import). Problems are shown at their field in plain words.
import { useEffect, useMemo, useRef, useState } from "react";
import { plainMessage, ApiError, type ProjectSpec } from "../api";
import { Form, type FieldDef, type FormValues } from "../forms";
import type { StudioContext } from "../App";
import { postForm } from "./http";
import { defaultValues, parameterFields, parameterSettings } from "./params";
import type { ImportCheck, ImportedTask, LibraryPackage, TaskEntry } from "./types";

function taskEntries(spec: ProjectSpec | null): TaskEntry[] {
  return ((spec?.tasks as TaskEntry[] | undefined) ?? []);
}

/** A free name for the task: the package's, or with a number after it. */
function freeName(base: string, spec: ProjectSpec | null): string {
  const taken = new Set([
    ...taskEntries(spec).map((t) => t.name),
    ...(spec?.virtual_kinematic_chains ?? []).map((v) => v.name.replace(/^VKC_/, "")),
  ]);
  if (!taken.has(base)) return base;
  for (let i = 2; ; i++) if (!taken.has(`${base}${i}`)) return `${base}${i}`;
}

/** Split the back end's problems to the dialog's fields (`body.bind.o1` → role o1, …). */
function place(errors: { path: string; message: string }[]) {
  const name: string[] = [], roles: Record<string, string> = {}, params: Record<string, string> = {}, other: string[] = [];
  for (const raw of errors) {
    const e = { path: raw.path, message: plainMessage(raw.message) }; // no request-field names (as_name)
    if (e.path === "body.as_name") name.push(e.message);
    else if (e.path.startsWith("body.bind.")) roles[e.path.slice("body.bind.".length)] = e.message;
    else if (e.path.startsWith("body.set.")) params[e.path.slice("body.set.".length)] = e.message;
    else other.push(e.message);
  }
  return { name, roles, params, other };
}

export function ImportDialog({ ctx, pkg, close, imported }: { ctx: StudioContext; pkg: LibraryPackage; close: () => void; imported: (task: ImportedTask) => void }) {
  const { info } = pkg;
  const project = ctx.running ?? ctx.draft;
  const frames = project.object_frames;
  const ROLES = Object.keys(info.roles);
  const [asName, setAsName] = useState(() => freeName(info.name, project));
  const [roles, setRoles] = useState<FormValues>(() => Object.fromEntries(ROLES.map((r) => [r, ""])));
  const fields = useMemo(() => parameterFields(info), [info]);
  const [values, setValues] = useState<FormValues>(() => defaultValues(info, fields));
  const [update, setUpdate] = useState(false);
  const [check, setCheck] = useState<ImportCheck | null>(null);
  const [checking, setChecking] = useState(false);
  const [failure, setFailure] = useState<{ path: string; message: string } | null>(null);
  const [importing, setImporting] = useState(false);
  const existing = taskEntries(project).find((t) => t.name === asName);
  const draftOnly = ctx.draft.object_frames.filter((f) => !frames.some((g) => g.name === f.name)).map((f) => f.name);

  const local = parameterSettings(info, fields, values);
  const bind = ROLES.filter((r) => roles[r]).map((r) => `${r}=${roles[r] as string}`);
  const request = { as_name: asName, bind, set: local.set, update: update && Boolean(existing) };
  const key = JSON.stringify(request);

  // the dry run, shortly after every change (with the parameters the fields accept; the
  // others have their message at the field already)
  const asked = useRef("");
  useEffect(() => {
    const timer = window.setTimeout(() => {
      asked.current = key; setChecking(true);
      postForm<ImportCheck>("/api/packages/check", pkg.file, pkg.filename, request)
        .then((c) => { if (asked.current === key) { setCheck(c); setFailure(null); } })
        .catch((e) => { if (asked.current === key) setFailure({ path: e instanceof ApiError ? e.path : "", message: e instanceof Error ? e.message : String(e) }); })
        .finally(() => { if (asked.current === key) setChecking(false); });
    }, 250);
    return () => window.clearTimeout(timer);
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [key]);

  const placed = place([...(check?.errors ?? []), ...(failure ? [failure] : [])]);
  const nameFields: FieldDef[] = [{ key: "as_name", label: "Task name", kind: "text", required: true, help: `its VKC becomes VKC_${asName || "NAME"}, its constraint-controllers CC_${asName || "NAME"} (the package's {task})` }];
  const roleFields: FieldDef[] = ROLES.map((r) => {
    const robot = info.roles[r]?.kind === "robot";
    return {
      key: r, label: `${r} (role)`, kind: "select", required: true,
      options: robot ? project.robots.map((b) => b.name) : frames.map((f) => f.name),
      help: `${info.roles[r]?.description ?? ""}: ${robot ? "a robot" : "an object frame"} of this project, the ${(info.roles[r]?.end ?? "").replace(/\{task\}/g, asName || "NAME")}`,
    };
  });
  const paramErrors = { ...placed.params, ...local.errors };
  const localProblems = Object.keys(local.errors).length;
  const ready = Boolean(check?.valid) && !localProblems && !checking && !importing && check !== null && asked.current === key;

  const doImport = async () => {
    setImporting(true);
    try {
      const result = await postForm<ImportedTask>("/api/packages/import", pkg.file, pkg.filename, request);
      imported(result);
    } catch (e) {
      const path = e instanceof ApiError ? e.path : "";
      const message = e instanceof Error ? e.message : String(e);
      const field = path === "body.bind" ? "body.bind.o1" : path === "body.set" ? "body.set" : path;
      setFailure({ path: field, message }); setCheck((c) => c && { ...c, valid: false });
    } finally { setImporting(false); }
  };

  const preview = check?.preview;
  return (
    <div className="modal-bg"><div className="modal library-dialog" data-testid="import-dialog">
      <h3>Import task package {info.name} <span className="muted">{info.version}</span></h3>
      {info.description && <p className="muted">{info.description}</p>}
      <div className="section">
        <div className="section-head">Name in this project</div>
        <Form idPrefix="import" fields={nameFields} values={{ as_name: asName }} errors={placed.name.length ? { as_name: placed.name.join("; ") } : {}} onChange={(_k, v) => setAsName(String(v))} />
        {existing && <label className="inline replace"><input type="checkbox" checked={update} onChange={(e) => setUpdate(e.target.checked)} data-testid="import-update" /> replace the imported task {existing.name} (version {existing.version}; its bindings and settings are kept unless changed here)</label>}
      </div>
      <div className="section">
        <div className="section-head">Roles → {ROLES.includes("robot") ? "robot, object frames" : "object frames"}</div>
        <Form idPrefix="import-role" fields={roleFields} values={roles} errors={placed.roles} onChange={(k, v) => setRoles((r) => ({ ...r, [k]: v }))} />
        {draftOnly.length > 0 && <p className="muted">Not running yet, so not offered: {draftOnly.join(", ")} (Configure first).</p>}
      </div>
      <div className="section">
        <div className="section-head">Parameters</div>
        {fields.length ? <Form idPrefix="import-param" fields={fields} values={values} errors={paramErrors} onChange={(k, v) => setValues((s) => ({ ...s, [k]: v }))} /> : <p className="muted">The package has no parameters.</p>}
      </div>
      <div className="section" data-testid="import-preview">
        <div className="section-head">What will be added {checking && <span className="muted">checking…</span>}</div>
        {preview && !localProblems ? (
          <ul className="preview">
            {preview.vkc && <li><span className="icon icon-vkc" />VKC <b>{preview.vkc.name}</b> ({preview.vkc.chain ?? "cartesian"}: {preview.vkc.o1} → {preview.vkc.o2})</li>}
            {preview.constraint_controllers.map((c) => <li key={c.name}><span className="icon icon-cc" />CC <b>{c.name}</b> (priority {c.priority ?? 1}, outputs {(c.outputs ?? []).join(" ") || "all"}{c.trajectory ? `, ${String(c.trajectory.type)} trajectory` : ""})</li>)}
            <li>task FSM: {preview.fsm ? <>installed as <code>{preview.fsm}</code></> : "none"}</li>
            <li>project.yaml: a <code>tasks:</code> entry {preview.entry.name}{preview.updated_from ? ` (updated from version ${preview.updated_from})` : ""}</li>
            <li className="muted">files: {preview.files.join(", ")}</li>
          </ul>
        ) : <p className="muted">{localProblems ? "Correct the fields marked in red." : check && !check.valid ? "Nothing yet: see the problems at the fields." : "…"}</p>}
        {placed.other.map((m) => <div key={m} className="error block" role="alert" data-testid="import-error">{m}</div>)}
      </div>
      <div className="buttons">
        <button onClick={close}>Cancel</button>
        <button className="primary" onClick={doImport} disabled={!ready} data-testid="import-submit">{importing ? "Importing…" : "Import"}</button>
      </div>
    </div></div>
  );
}
