// The save dialog: what changes, path by path, and the text diff of project.yaml as the back
// end will write it (POST /api/studio/preview runs the same path as saving, without writing).
import { useEffect, useState } from "react";
import { api, type ProjectSpec, type SavePreview } from "./api";
import type { Change } from "./draft";

/** The lines of a unified diff with their kind, for colouring. */
export function diffLines(diff: string): { kind: "add" | "del" | "hunk" | "file" | "same"; text: string }[] {
  return diff.split("\n").filter((l, i, all) => l.length || i < all.length - 1).map((text) => ({
    kind: text.startsWith("+++") || text.startsWith("---") ? "file" : text.startsWith("@@") ? "hunk" : text.startsWith("+") ? "add" : text.startsWith("-") ? "del" : "same",
    text,
  }));
}

export function SaveDialog({ draft, changes, tunedCount, cancel, save }: { draft: ProjectSpec; changes: Change[]; tunedCount: number; cancel: () => void; save: () => void }) {
  const [preview, setPreview] = useState<SavePreview | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [showTable, setShowTable] = useState(false);
  useEffect(() => { api<SavePreview>("POST", "/api/studio/preview", { project: draft }).then(setPreview).catch((e) => setError(String(e.message ?? e))); }, [draft]);
  const lines = preview ? diffLines(preview.diff) : [];
  return (
    <div className="modal-bg" onKeyDown={(e) => { if (e.key === "Escape") cancel(); }}>
      <div className="modal save-modal" data-testid="save-dialog">
        <h3>Save project.yaml</h3>
        {changes.length ? <p>{changes.length} change(s) will be written to the file; comments and formatting you wrote stay:</p> : <p>The draft is the same as the file.</p>}
        {error && <div className="error block" role="alert">The preview failed: {error}</div>}
        {!preview && !error && <div className="muted">computing the diff…</div>}
        {preview && (preview.diff
          ? <pre className="diff" data-testid="save-diff">{lines.map((l, i) => <div key={i} className={`diff-${l.kind}`}>{l.text || " "}</div>)}</pre>
          : <div className="muted" data-testid="save-diff-empty">the file stays as it is</div>)}
        {changes.length > 0 && <button className="small" onClick={() => setShowTable(!showTable)}>{showTable ? "hide" : "show"} the changes by path</button>}
        {showTable && <table className="changes"><thead><tr><th>where</th><th>file now</th><th>after saving</th></tr></thead>
          <tbody>{changes.map((c) => <tr key={c.path}><td>{c.path}</td><td>{c.before}</td><td>{c.after}</td></tr>)}</tbody></table>}
        {tunedCount > 0 && <p className="muted">Live-tuned values are not saved: use “save as default” on the task.</p>}
        <div className="buttons"><button onClick={cancel}>Cancel</button><button className="primary" onClick={save} data-testid="confirm-save" autoFocus>Save</button></div>
      </div>
    </div>
  );
}
