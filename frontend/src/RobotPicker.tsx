// The robot picker of the Add dialog: every model of example-robot-data (GET /api/robots:
// name, DOF, category, a thumbnail rendered by the server from its meshes), filtered by
// category and name, and the upload of a URDF with its meshes as a zip
// (POST /api/robots/upload), which lands in the project's robots/NAME/ folder.
import { useEffect, useMemo, useState } from "react";
import { api, tokenQuery } from "./api";
import { postForm } from "./library/http";
import "./robotPicker.css";

export interface RobotModel {
  name: string; category: string; dof: number; end_effectors: string[]; joints: string[];
  source: string; description: string; mobile_base: boolean; error: string; thumbnail: string;
}
interface InstalledRobot { folder: string; model: string; dof: number; joints: string[] }

const CATEGORY_LABELS: Record<string, string> = {
  arm: "arms", dual_arm: "dual arms", mobile_manipulator: "mobile manipulators", humanoid: "humanoids",
  legged: "legged", hand: "hands", aerial: "aerial", other: "other",
};

/** The address of a thumbnail with the session's token (an <img> cannot send headers). */
function withToken(url: string): string {
  return tokenQuery ? `${url}?${tokenQuery}` : url;
}

export function RobotPicker({ value, onPick }: { value: string | undefined; onPick: (model: string, robot?: RobotModel) => void }) {
  const [robots, setRobots] = useState<RobotModel[] | null>(null);
  const [failure, setFailure] = useState<string | null>(null);
  const [category, setCategory] = useState("arm");
  const [filter, setFilter] = useState("");
  const [uploadName, setUploadName] = useState("");
  const [file, setFile] = useState<File | null>(null);
  const [uploading, setUploading] = useState(false);
  const [uploadMessage, setUploadMessage] = useState<{ ok: boolean; text: string } | null>(null);

  useEffect(() => {
    let alive = true;
    api<{ robots: RobotModel[] }>("GET", "/api/robots")
      .then((r) => { if (alive) setRobots(r.robots); })
      .catch((e) => { if (alive) setFailure(String(e.message ?? e)); });
    return () => { alive = false; };
  }, []);

  const categories = useMemo(() => [...new Set((robots ?? []).map((r) => r.category))], [robots]);
  const shown = useMemo(() => (robots ?? []).filter((r) => (filter ? r.name.toLowerCase().includes(filter.toLowerCase()) : r.category === category)), [robots, category, filter]);

  const upload = async () => {
    if (!file || !uploadName) { setUploadMessage({ ok: false, text: "choose a zip and give the robot a folder name" }); return; }
    setUploading(true); setUploadMessage(null);
    try {
      const installed = await postForm<InstalledRobot>("/api/robots/upload", file, file.name, { name: uploadName });
      setUploadMessage({ ok: true, text: `installed in ${installed.folder} (${installed.dof} joints)` });
      onPick(installed.model);
    } catch (e) {
      setUploadMessage({ ok: false, text: String((e as Error).message ?? e) });
    } finally { setUploading(false); }
  };

  return (
    <div className="robot-picker" data-testid="robot-picker">
      <div className="robot-picker-bar">
        <select aria-label="category" value={category} onChange={(e) => { setCategory(e.target.value); setFilter(""); }} data-testid="robot-category">
          {categories.map((c) => <option key={c} value={c}>{CATEGORY_LABELS[c] ?? c}</option>)}
        </select>
        <input aria-label="search robots" placeholder="search all models" value={filter} onChange={(e) => setFilter(e.target.value)} data-testid="robot-search" />
      </div>
      {failure && <div className="error" role="alert">cannot list the robot models: {failure}</div>}
      {!robots && !failure && <div className="muted">loading the robot models…</div>}
      <div className="robot-grid" role="listbox" aria-label="robot models">
        {shown.map((r) => (
          <button key={r.name} type="button" role="option" aria-selected={value === r.name} disabled={!!r.error}
            className={`robot-card${value === r.name ? " selected" : ""}`} title={r.error || `${r.description}\nend effector: ${r.end_effectors[0] ?? "–"}\n${r.source}`}
            onClick={() => onPick(r.name, r)} data-testid={`robot-card-${r.name}`}>
            {r.error ? <div className="robot-thumb broken">✕</div> : <img className="robot-thumb" src={withToken(r.thumbnail)} alt="" loading="lazy" width={96} height={96} />}
            <span className="robot-name">{r.name}</span>
            <span className="muted">{r.error ? "cannot be loaded" : `${r.dof} DOF${r.mobile_base ? " · mobile" : ""}`}</span>
          </button>
        ))}
      </div>
      <details className="robot-upload">
        <summary>Upload a URDF with its meshes (zip)…</summary>
        <div className="robot-upload-row">
          <input type="file" accept=".zip,application/zip" aria-label="robot zip" onChange={(e) => setFile(e.target.files?.[0] ?? null)} data-testid="robot-upload-file" />
          <input placeholder="folder name (robots/NAME)" aria-label="robot folder name" value={uploadName} onChange={(e) => setUploadName(e.target.value)} data-testid="robot-upload-name" />
          <button type="button" onClick={upload} disabled={uploading} data-testid="robot-upload-submit">{uploading ? "checking…" : "Upload"}</button>
        </div>
        {uploadMessage && <div className={uploadMessage.ok ? "muted" : "error"} role={uploadMessage.ok ? "status" : "alert"}>{uploadMessage.text}</div>}
      </details>
    </div>
  );
}
