// The library workspace: the tasks of the project (export one as a package: a zip
// download) and the task packages on disk (packages/ of the project folder) and uploaded
// here; "Import…" opens the dialog that binds a package's roles and sets its parameters.
import { useCallback, useEffect, useRef, useState } from "react";
import { api, type ProjectSpec } from "../api";
import type { WorkspaceProps } from "../workspaces";
import { Term } from "../glossary";
import { getZip, postForm, saveBlob } from "./http";
import { ImportDialog } from "./ImportDialog";
import { importedCcs } from "./ImportedTasks";
import type { ImportedTask, LibraryPackage, PackageInfo, PackageList, TaskEntry } from "./types";

function message(e: unknown): string {
  return e instanceof Error ? e.message : String(e); // the message says what is wrong; request paths mean nothing here
}

function tasksOf(spec: ProjectSpec): TaskEntry[] {
  return (spec.tasks as TaskEntry[] | undefined) ?? [];
}

/** ‖e‖ per unit kind (m, rad) of a CC's live error: never one norm over metres and radians. */
function errorByUnit(e: number[], units: string[] | undefined): string {
  if (!units || units.length !== e.length) return "(units not known yet)";
  return [...new Set(units)].sort().map((u) => `‖e‖ = ${Math.hypot(...e.filter((_, i) => units[i] === u)).toFixed(4)} ${u}`).join(", ");
}

export function LibraryPanel({ ctx }: WorkspaceProps) {
  const project = ctx.running ?? ctx.draft;
  const [disk, setDisk] = useState<PackageList | null>(null);
  const [uploaded, setUploaded] = useState<LibraryPackage[]>([]);
  const [importing, setImporting] = useState<LibraryPackage | null>(null);
  const [problem, setProblem] = useState<string | null>(null);
  const [notice, setNotice] = useState<string | null>(null);
  const [version, setVersion] = useState("1.0.0");
  const fileInput = useRef<HTMLInputElement>(null);

  const reload = useCallback(async () => {
    try { setDisk(await api<PackageList>("GET", "/api/packages")); }
    catch (e) { setProblem(`listing the packages: ${message(e)}`); }
  }, []);
  useEffect(() => { void reload(); }, [reload]);

  const exportTask = async (vkc: string) => {
    setProblem(null);
    try {
      const query = new URLSearchParams({ version }).toString();
      const { blob, filename } = await getZip(`/api/tasks/${encodeURIComponent(vkc)}/package?${query}`, `${vkc}.zip`);
      saveBlob(blob, filename);
      // the exported package is listed here too (read back like an upload), ready to import
      const info = await postForm<PackageInfo>("/api/packages/inspect", blob, filename);
      const pkg = { info: { ...info, id: `exported: ${filename}` }, file: blob, filename };
      setUploaded((list) => [...list.filter((p) => p.filename !== filename), pkg]);
      setNotice(`exported ${vkc} as ${filename} (downloaded, and listed under Task packages)`); ctx.log("info", `library: exported ${vkc} as ${filename}`);
    } catch (e) { setProblem(`export of ${vkc}: ${message(e)}`); ctx.log("error", `export of ${vkc}: ${message(e)}`); }
  };

  const upload = async (file: File) => {
    setProblem(null);
    try {
      const info = await postForm<PackageInfo>("/api/packages/inspect", file, file.name);
      const pkg = { info: { ...info, id: `upload: ${file.name}` }, file, filename: file.name };
      setUploaded((list) => [...list.filter((p) => p.filename !== file.name), pkg]);
      setImporting(pkg);
    } catch (e) { setProblem(`${file.name} cannot be imported: ${message(e)}`); }
  };

  const openDisk = async (info: PackageInfo) => {
    setProblem(null);
    try {
      const name = info.id.split("/").pop() as string;
      const { blob, filename } = await getZip(`/api/packages/${encodeURIComponent(name)}/download`, `${name}.zip`);
      return { info, file: blob, filename };
    } catch (e) { setProblem(`${info.id}: ${message(e)}`); return null; }
  };

  const imported = async (task: ImportedTask) => {
    const entry = task.entry;
    setImporting(null);
    // the back end wrote project.yaml and rebuilt the session: the draft gets the same
    // tasks: entry, and the saved file and running project are read again
    ctx.edit((spec) => {
      const list = tasksOf(spec).filter((t) => t.name !== entry.name);
      const at = tasksOf(spec).findIndex((t) => t.name === entry.name);
      list.splice(at < 0 ? list.length : at, 0, entry);
      return { ...spec, tasks: list };
    }, `imported task ${entry.name} from a package`);
    try { await ctx.reloadSaved(); } catch (e) { ctx.log("error", `reading the project again: ${message(e)}`); }
    const what = [...(task.vkc ? [task.vkc.name] : []), ...task.tasks.map((t) => t.spec.name)].join(", ");
    const fsm = task.fsm ? `; task FSM ${task.fsm}` : "";
    setNotice(`${task.updated_from ? `updated ${entry.name} from version ${task.updated_from} to ${entry.version}` : `imported ${entry.name}`}: ${what}${fsm}`);
    ctx.log("info", `library: imported ${entry.name} (${what}) from package ${entry.package} ${entry.version}`);
    void reload();
  };

  const live = ctx.live.frame?.tasks ?? {};
  const packages: { pkg: PackageInfo; open: () => Promise<LibraryPackage | null> }[] = [
    ...(disk?.packages ?? []).map((p) => ({ pkg: p, open: () => openDisk(p) })),
    ...uploaded.map((u) => ({ pkg: u.info, open: async () => u })),
  ];

  return (
    <div className="library" data-testid="library">
      <section className="library-column">
        <h3><Term term="task">Tasks</Term> of {project.name}</h3>
        <p className="muted">A task is a VKC with every constraint-controller on it, or a CC on a robot's joints. Its package names no frame or robot of this project: the VKC's two object frames become the roles o1 and o2, the robot whose joints it constrains the role robot. The export takes the running project{ctx.running ? "" : " (not loaded yet)"}; Configure first to include draft changes.</p>
        <label className="inline">package version <input className="num" value={version} onChange={(e) => setVersion(e.target.value)} data-testid="export-version" /></label>
        <table className="library-table">
          <thead><tr><th>task</th><th>chain: o1 → o2</th><th>constraint-controllers</th><th /></tr></thead>
          <tbody>
            {project.virtual_kinematic_chains.map((v) => {
              const ccs = project.constraint_controllers.filter((c) => c.vkc === v.name);
              return (
                <tr key={v.name} data-task={v.name}>
                  <td><span className="icon icon-vkc" />{v.name}</td>
                  <td>{v.chain ?? "cartesian"}: {v.o1} → {v.o2}</td>
                  <td>{ccs.map((c) => c.name).join(", ") || <span className="muted">none: nothing to export</span>}</td>
                  <td><button className="small" disabled={!ccs.length} onClick={() => exportTask(v.name)} data-testid={`export-${v.name}`} title="Download the task as a package zip">Export as package</button></td>
                </tr>
              );
            })}
            {project.constraint_controllers.filter((c) => !c.vkc).map((c) => (
              <tr key={c.name} data-task={c.name}><td><span className="icon icon-cc" />{c.name}</td><td>robot joints (role robot)</td><td>{c.name}</td><td><button className="small" onClick={() => exportTask(c.name)} data-testid={`export-${c.name}`} title="Download the CC as a package zip: its robot becomes the role robot">Export as package</button></td></tr>
            ))}
            {tasksOf(project).map((t) => {
              const ccs = importedCcs(ctx, t.name);
              const running = ccs.map((c) => live[c]).find(Boolean);
              return (
                <tr key={`task-${t.name}`} data-task={t.name} data-testid={`imported-${t.name}`}>
                  <td><span className="icon icon-package" />{t.name} <span className="mark pkg" title={`imported from ${t.package}`}>package {t.version}</span></td>
                  <td>{Object.entries(t.bind).map(([role, name]) => `${role} → ${name}`).join(", ")}</td>
                  <td>{ccs.join(", ")}{running ? <span className="mark live" data-testid={`running-${t.name}`}>running: {errorByUnit(running.e, ctx.live.hello?.units?.[ccs.find((c) => live[c]) ?? ""])}</span> : null}</td>
                  <td><button className="small" onClick={async () => { const p = disk?.packages.find((x) => x.id === t.package); if (p) { const l = await openDisk(p); if (l) saveBlob(l.file, l.filename); } }} title="Download the package it came from">Download package</button></td>
                </tr>
              );
            })}
          </tbody>
        </table>
      </section>
      <section className="library-column">
        <h3>Task packages <span className="spacer" />
          <button className="primary" onClick={() => fileInput.current?.click()} data-testid="import-package">Import…</button>
          <input ref={fileInput} type="file" accept=".zip,application/zip" style={{ display: "none" }} data-testid="import-file"
            onChange={(e) => { const f = e.target.files?.[0]; e.target.value = ""; if (f) void upload(f); }} />
        </h3>
        <p className="muted">Packages in the project folder (<code>packages/</code>: imported tasks and package zips placed there) and packages uploaded here. Nothing in a package is executed; it is checked before anything is written.</p>
        {notice && <div className="notice" data-testid="library-notice">{notice} <button className="small" onClick={() => setNotice(null)}>✕</button></div>}
        {problem && <div className="error block" role="alert" data-testid="library-error">{problem}</div>}
        {!packages.length && <p className="empty">No packages yet: export a task, or Import… a package zip.</p>}
        <ul className="packages">
          {packages.map(({ pkg, open }) => (
            <li key={pkg.id} className="package" data-package={pkg.id}>
              <div className="package-head"><b>{pkg.name}</b> {pkg.version} <span className={`mark ${pkg.source === "upload" ? "new" : "off"}`} data-testid="package-source">{pkg.id.startsWith("exported: ") ? "exported here" : pkg.source === "upload" ? "uploaded" : pkg.id}</span>
                {pkg.imported_as.length > 0 && <span className="muted"> imported as {pkg.imported_as.join(", ")}</span>}
                <span className="spacer" />
                <button className="small" onClick={async () => { const l = await open(); if (l) setImporting(l); }} data-testid={`import-${pkg.id}`}>Import…</button>
              </div>
              {pkg.description && <div className="muted">{pkg.description}</div>}
              <div className="package-body">
                {pkg.vkc ? `VKC ${pkg.vkc.name} (${pkg.vkc.chain ?? "cartesian"}); ` : "no VKC (joints of the role robot); "}CCs {pkg.constraint_controllers.map((c) => c.name).join(", ")}; roles {Object.entries(pkg.roles).map(([r, i]) => `${r}: ${i.description}`).join("; ")}; parameters {Object.keys(pkg.parameters.properties ?? {}).join(", ") || "none"}{pkg.fsm ? `; task FSM ${pkg.fsm}` : ""}
              </div>
            </li>
          ))}
        </ul>
        {(disk?.problems ?? []).map((p) => <div key={p.id} className="error block">{p.id}: {p.message}</div>)}
      </section>
      {importing && <ImportDialog ctx={ctx} pkg={importing} close={() => setImporting(null)} imported={imported} />}
    </div>
  );
}
