// A robot's joint weights Wq in the inspector: one weight field and a lock per joint.
// A change goes to the running session (PUT /api/scene/robots/{name}/joint-weights, the
// next tick) and into the draft (Save keeps it). Larger weight = the joint moves less;
// locked = it does not move (Wq → ∞).
import { useEffect, useState } from "react";
import { api } from "./api";
import type { StudioContext } from "./App";
import { Term } from "./glossary";

export interface JointWeightsView { robot: string; weights: Record<string, number>; locked: string[] }

export function JointWeights({ ctx, robot }: { ctx: StudioContext; robot: string }) {
  const [view, setView] = useState<JointWeightsView | null>(null);
  const [texts, setTexts] = useState<Record<string, string>>({});
  const [error, setError] = useState<string | null>(null);
  const url = `/api/scene/robots/${encodeURIComponent(robot)}/joint-weights`;
  const show = (v: JointWeightsView) => { setView(v); setTexts(Object.fromEntries(Object.entries(v.weights).map(([j, w]) => [j, String(w)]))); };
  const inSession = ctx.running?.robots.some((r) => r.name === robot) ?? false;
  useEffect(() => { setView(null); api<JointWeightsView>("GET", url).then(show).catch(() => setView(null)); }, [url, inSession]);
  if (!view) return <div className="section"><div className="section-head"><Term term="wq">Joint weights Wq</Term></div><div className="muted">not in the session yet: Configure or Start</div></div>;
  const send = (patch: { weights?: Record<string, number>; locked?: string[] }) => {
    api<JointWeightsView>("PUT", url, patch).then((v) => {
      show(v); setError(null);
      ctx.edit((spec) => { const r = spec.robots.find((x) => x.name === robot); if (r) { r.joint_weights = v.weights; r.locked_joints = v.locked; } return spec; }, `${robot}: joint weights`);
    }).catch((e) => setError(String(e.message ?? e)));
  };
  const commit = (joint: string) => {
    const value = Number(texts[joint]);
    if (!Number.isFinite(value) || value <= 0) { setError(`the weight of ${joint} must be a number > 0 (lock the joint instead of an infinite weight)`); return; }
    if (value !== view.weights[joint]) send({ weights: { [joint]: value } });
  };
  const lock = (joint: string, locked: boolean) => send({ locked: locked ? [...view.locked, joint] : view.locked.filter((j) => j !== joint) });
  return (
    <div className="section live-section" data-testid="joint-weights">
      <div className="section-head"><Term term="wq">Joint weights Wq</Term> <span className="muted">(live and draft; larger = the joint moves less)</span></div>
      <table className="values"><thead><tr><th>joint</th><th>weight</th><th>locked</th></tr></thead><tbody>
        {Object.keys(view.weights).map((joint) => (
          <tr key={joint}>
            <td>{joint}</td>
            <td><input className="num" type="text" aria-label={`weight of ${joint}`} data-testid={`wq-${joint}`} value={texts[joint] ?? ""}
              onChange={(e) => setTexts((t) => ({ ...t, [joint]: e.target.value }))} onBlur={() => commit(joint)} onKeyDown={(e) => { if (e.key === "Enter") commit(joint); }} /></td>
            <td><input type="checkbox" aria-label={`lock ${joint}`} data-testid={`lock-${joint}`} checked={view.locked.includes(joint)} onChange={(e) => lock(joint, e.target.checked)} /></td>
          </tr>
        ))}
      </tbody></table>
      {error && <div className="error" role="alert">{error}</div>}
    </div>
  );
}
