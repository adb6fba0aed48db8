// The joint list of a custom VKC chain (chain: custom): one row per 1-DOF virtual joint
// from o1 to o2 — its name (the feature coordinate), kind (translation [m] or rotation
// [rad]), axis and the fixed offset T_before from the previous joint (xyz [m], rpy [rad]).
import type { Json } from "./api";
import "./joints.css";

export interface JointRow { name: string; kind: string; axis: string; xyz: string; rpy: string }

export const JOINT_KINDS = ["translation", "rotation"];
export const JOINT_AXES = ["x", "y", "z", "-x", "-y", "-z"];
/** The cartesian chain as rows: a starting point for a custom chain. */
export const CARTESIAN_ROWS: JointRow[] = [
  ...["x", "y", "z"].map((a) => ({ name: a, kind: "translation", axis: a, xyz: "", rpy: "" })),
  ...["x", "y", "z"].map((a) => ({ name: `r${a}`, kind: "rotation", axis: a, xyz: "", rpy: "" })),
];

function triple(text: string): number[] | null | "bad" {
  const parts = text.split(/[\s,;]+/).filter((p) => p.length);
  if (!parts.length) return null;
  const values = parts.map(Number);
  return values.length === 3 && values.every((v) => Number.isFinite(v)) ? values : "bad";
}

/** Rows of a spec's `joints` list. */
export function jointRows(joints: unknown): JointRow[] {
  if (!Array.isArray(joints)) return [];
  return joints.map((j: Record<string, unknown>) => {
    const t = (j.T_before ?? {}) as { xyz?: number[]; rpy?: number[] };
    const text = (v: number[] | undefined) => (v && v.some((x) => x !== 0) ? v.join(", ") : "");
    return { name: String(j.name ?? ""), kind: String(j.kind ?? "translation"), axis: String(j.axis ?? "z"), xyz: text(t.xyz), rpy: text(t.rpy) };
  });
}

/** The spec's `joints` list of rows, or the first problem ("joint 3: …"). */
export function parseJointRows(rows: JointRow[]): { value?: Json; error?: string } {
  if (rows.length < 6) return { error: `a VKC needs at least 6 virtual joints to reach every relative pose; got ${rows.length}` };
  const out: Json[] = [];
  const seen = new Map<string, number>();
  for (const [i, row] of rows.entries()) {
    const name = row.name.trim();
    if (!name) return { error: `joint ${i + 1}: a name is required (it names the feature coordinate)` };
    if (seen.has(name)) return { error: `joint ${i + 1}: the name '${name}' is already joint ${(seen.get(name) as number) + 1}'s` };
    seen.set(name, i);
    const xyz = triple(row.xyz), rpy = triple(row.rpy);
    if (xyz === "bad") return { error: `joint ${i + 1}: offset xyz needs 3 numbers [m] (empty: 0, 0, 0)` };
    if (rpy === "bad") return { error: `joint ${i + 1}: offset rpy needs 3 numbers [rad] (empty: 0, 0, 0)` };
    const joint: Record<string, Json> = { name, kind: row.kind, axis: row.axis };
    if (xyz || rpy) joint.T_before = { xyz: xyz ?? [0, 0, 0], rpy: rpy ?? [0, 0, 0] };
    out.push(joint);
  }
  return { value: out };
}

/** The row an error message is about ("joint 3: …" or "joints.2.kind: …"), 0-based. */
function errorRow(error: string | undefined): number | null {
  const m = error?.match(/^joint (\d+):/) ?? error?.match(/joints\.(\d+)\./);
  if (!m) return null;
  return error?.startsWith("joint ") ? Number(m[1]) - 1 : Number(m[1]);
}

export function JointTable({ id, rows, error, onChange }: { id: string; rows: JointRow[]; error?: string; onChange: (rows: JointRow[]) => void }) {
  const bad = errorRow(error);
  const set = (i: number, patch: Partial<JointRow>) => onChange(rows.map((r, k) => (k === i ? { ...r, ...patch } : r)));
  const move = (i: number, to: number) => { const next = rows.slice(); const [r] = next.splice(i, 1); next.splice(to, 0, r); onChange(next); };
  const unused = () => { let k = rows.length + 1; while (rows.some((r) => r.name === `q${k}`)) k++; return `q${k}`; };
  return (
    <div className="joint-table" id={id} data-testid="joint-table">
      <div className="joint-head"><span>#</span><span>name χf</span><span>kind</span><span>axis</span></div>
      {rows.map((r, i) => (
        <div className={`joint-row ${bad === i ? "invalid" : ""}`} key={i} data-testid={`joint-row-${i}`}>
          <div className="joint-main">
            <span className="joint-index">{i + 1}</span>
            <input aria-label={`joint ${i + 1} name`} data-testid={`joint-${i}-name`} value={r.name} aria-invalid={bad === i} onChange={(e) => set(i, { name: e.target.value })} />
            <select aria-label={`joint ${i + 1} kind`} data-testid={`joint-${i}-kind`} value={r.kind} onChange={(e) => set(i, { kind: e.target.value })}>
              {JOINT_KINDS.map((k) => <option key={k} value={k}>{k === "translation" ? "translation [m]" : "rotation [rad]"}</option>)}
            </select>
            <select aria-label={`joint ${i + 1} axis`} data-testid={`joint-${i}-axis`} value={r.axis} onChange={(e) => set(i, { axis: e.target.value })}>
              {JOINT_AXES.map((a) => <option key={a} value={a}>{a}</option>)}
            </select>
          </div>
          <div className="joint-offset">
            <span className="hint" title="offset of this joint from the previous joint's frame (o1 for the first): x, y, z">offset [m]</span>
            <input aria-label={`joint ${i + 1} offset xyz`} data-testid={`joint-${i}-xyz`} placeholder="0, 0, 0" inputMode="decimal" value={r.xyz} onChange={(e) => set(i, { xyz: e.target.value })} />
            <span className="hint" title="roll, pitch, yaw of the offset (URDF: R = Rz·Ry·Rx)">rpy [rad]</span>
            <input aria-label={`joint ${i + 1} offset rpy`} data-testid={`joint-${i}-rpy`} placeholder="0, 0, 0" inputMode="decimal" value={r.rpy} onChange={(e) => set(i, { rpy: e.target.value })} />
            <span className="joint-buttons">
              <button type="button" className="small" title="move up" aria-label={`move joint ${i + 1} up`} disabled={i === 0} onClick={() => move(i, i - 1)}>↑</button>
              <button type="button" className="small" title="move down" aria-label={`move joint ${i + 1} down`} disabled={i === rows.length - 1} onClick={() => move(i, i + 1)}>↓</button>
              <button type="button" className="small danger" title="remove" aria-label={`remove joint ${i + 1}`} data-testid={`joint-${i}-remove`} onClick={() => onChange(rows.filter((_, k) => k !== i))}>✕</button>
            </span>
          </div>
        </div>
      ))}
      <div className="buttons joint-add">
        <button type="button" className="small" data-testid="joint-add" onClick={() => onChange([...rows, { name: unused(), kind: "rotation", axis: "z", xyz: "", rpy: "" }])}>+ joint</button>
        {rows.length === 0 && <button type="button" className="small" data-testid="joint-cartesian" onClick={() => onChange(CARTESIAN_ROWS.map((r) => ({ ...r })))}>start from the cartesian chain</button>}
        <span className="hint">{rows.length} joint{rows.length === 1 ? "" : "s"} (at least 6), o1 → o2</span>
      </div>
    </div>
  );
}
