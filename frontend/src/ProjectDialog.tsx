// "Open…" and "New…": the project folders of the server's projects root; switching the
// session to another project (POST /api/studio/open, /api/studio/new) after a warning when
// the draft has unsaved changes. The page then reloads: saved, draft and run all start anew.
import { useEffect, useState } from "react";
import { api, ApiError, type OpenedProject, type ProjectEntry } from "./api";

export type ProjectDialogMode = "open" | "new";

const FOLDER = /^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$/;

export function ProjectDialog({ mode, unsaved, close, opened, switching, initial }: {
  mode: ProjectDialogMode; unsaved: number; close: () => void;
  /** the project chosen when the dialog opens (Open…) */
  initial?: string;
  /** called just before the session is asked to switch (with the folder), and with null
   * when the switch was refused: the studio sets its 3D view aside meanwhile */
  switching?: (folder: string | null) => void;
  /** called once the session runs the other project (the page reloads) */
  opened: (result: OpenedProject) => void;
}) {
  const [projects, setProjects] = useState<ProjectEntry[] | null>(null);
  const [choice, setChoice] = useState<string>(initial ?? "");
  const [name, setName] = useState("");
  const [template, setTemplate] = useState("empty");
  const [error, setError] = useState<string | null>(null);
  const [nameError, setNameError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  const [discard, setDiscard] = useState(false);
  useEffect(() => { api<ProjectEntry[]>("GET", "/api/studio/projects").then(setProjects).catch((e) => setError(String(e.message ?? e))); }, []);

  const submit = async () => {
    setError(null);
    if (mode === "new") {
      if (!FOLDER.test(name)) { setNameError("letters, digits, _ and -, starting with a letter or digit"); return; }
      if (projects?.some((p) => p.name === name)) { setNameError(`${name} exists already`); return; }
    } else if (!choice) { setError("pick a project"); return; }
    if (unsaved && !discard) { setError("the draft has unsaved changes: tick the box to discard them, or Cancel and save first"); return; }
    setBusy(true);
    switching?.(mode === "new" ? name : choice);
    try {
      const result = mode === "new"
        ? await api<OpenedProject>("POST", "/api/studio/new", { name, template })
        : await api<OpenedProject>("POST", "/api/studio/open", { path: choice });
      opened(result);
    } catch (e) {
      switching?.(null);
      const text = e instanceof ApiError ? e.message : String(e);
      if (e instanceof ApiError && e.path === "name") setNameError(text); else setError(text);
    } finally { setBusy(false); }
  };

  return (
    <div className="modal-bg" onKeyDown={(e) => { if (e.key === "Escape") close(); }}>
      <div className="modal project-dialog" data-testid={`${mode}-project-dialog`}>
        <h3>{mode === "open" ? "Open a project" : "New project"}</h3>
        {mode === "open" ? (
          <ul className="project-list" role="listbox" aria-label="projects">
            {projects === null && !error && <li className="muted">loading…</li>}
            {projects?.map((p) => (
              <li key={p.name} role="option" aria-selected={choice === p.name} className={`${choice === p.name ? "selected" : ""} ${p.open ? "is-open" : ""}`}
                onClick={() => { if (!p.open) setChoice(p.name); }} onDoubleClick={() => { if (!p.open) { setChoice(p.name); } }} data-project={p.name}>
                <b>{p.name}</b>{p.open && <span className="mark">open now</span>}
                {p.description && <div className="muted">{p.description}</div>}
              </li>
            ))}
          </ul>
        ) : (
          <div className="form">
            <div className={`field ${nameError ? "invalid" : ""}`}>
              <label htmlFor="new-project-name">folder name *</label>
              <div className="control">
                <input id="new-project-name" type="text" value={name} autoFocus aria-invalid={Boolean(nameError)} onChange={(e) => { setName(e.target.value); setNameError(null); }} />
                {nameError ? <div className="error" role="alert" data-field="name">{nameError}</div> : <div className="help">a new folder beside the other projects; the project gets this name</div>}
              </div>
            </div>
            <div className="field">
              <label htmlFor="new-project-template">start from</label>
              <div className="control">
                <select id="new-project-template" value={template} onChange={(e) => setTemplate(e.target.value)}>
                  <option value="empty">empty (a Panda, nothing else)</option>
                  {projects?.map((p) => <option key={p.name} value={p.name}>a copy of {p.name}</option>)}
                </select>
              </div>
            </div>
          </div>
        )}
        {unsaved > 0 && (
          <label className="warning" data-testid="discard-warning">
            <input type="checkbox" checked={discard} onChange={(e) => setDiscard(e.target.checked)} data-testid="discard-draft" />
            {" "}The draft has {unsaved} unsaved change(s). Leaving this project discards them.
          </label>
        )}
        <p className="muted">The running session stops (the robots hold still) and the {mode === "open" ? "chosen" : "new"} project is loaded, idle at t = 0.</p>
        {error && <div className="error block" role="alert">{error}</div>}
        <div className="buttons">
          <button onClick={close}>Cancel</button>
          <button className="primary" onClick={submit} disabled={busy || (mode === "open" && !choice) || (unsaved > 0 && !discard)} data-testid={`confirm-${mode}`}>{busy ? "loading…" : mode === "open" ? "Open" : "Create and open"}</button>
        </div>
      </div>
    </div>
  );
}
