// A robot's start pose: the joint positions q it has at t = 0 (after Configure or Reset),
// set with one slider per joint within the joint's position limits; empty in the project:
// the model's home pose. "Check reachability" runs the draft off-line from this pose
// (POST /api/studio/reach) and says, per CC, whether it reaches its target.
import { useState } from "react";
import type { ProjectSpec } from "./api";
import type { ReachReport, StudioContext } from "./App";
import { withTuned } from "./draft";
import { Term } from "./glossary";

const FALLBACK = Math.PI; // a joint without limits: ±π around 0

function fmt(v: number): string { return (Math.abs(v) < 5e-4 ? 0 : v).toFixed(3); }

/** The report as one line per CC and the joints outside their limits. */
export function ReachResult({ report }: { report: ReachReport }) {
  const worst = (e: Record<string, number>) => Object.entries(e).map(([u, v]) => `${u === "m" ? (v * 1000).toFixed(1) + " mm" : v.toFixed(3) + " rad"}`).join(", ") || "—";
  return (
    <div className={`reach ${report.reachable ? "ok" : "warn"}`} data-testid="reach-result" data-reachable={report.reachable}>
      <b>{report.reachable ? "✓ Reachable" : "✗ Not every task is reached"}</b> <span className="muted">(the draft run off-line for {report.seconds.toFixed(1)} s from this start pose, without skills)</span>
      {report.outside_limits.length > 0 && <div className="error">outside the joint limits: {report.outside_limits.join(", ")}</div>}
      <table className="values"><thead><tr><th>CC</th><th>error at start</th><th>after {report.seconds.toFixed(1)} s</th><th /></tr></thead><tbody>
        {report.tasks.map((t) => (
          <tr key={t.name} data-testid={`reach-${t.name}`} className={t.active && !t.reached ? "tuned" : ""}>
            <td>{t.name}</td><td>{t.active ? worst(t.start) : "inactive"}</td><td>{t.active ? worst(t.end) : "(switched on by the skills)"}</td>
            <td>{!t.active ? "" : t.reached ? "✓" : "✗ off target"}</td>
          </tr>
        ))}
      </tbody></table>
      {!report.reachable && <div className="help">A task still off target after {report.seconds.toFixed(1)} s is out of the robot's reach from here, fights a task of higher priority, or is held at a joint limit: move the start pose, the object or the target.</div>}
    </div>
  );
}

export function StartPose({ ctx, robot }: { ctx: StudioContext; robot: string }) {
  const spec = ctx.draft.robots.find((r) => r.name === robot);
  const model = ctx.modelOf(robot);
  const [report, setReport] = useState<ReachReport | null>(null);
  const [checking, setChecking] = useState(false);
  const [problem, setProblem] = useState<string | null>(null);
  if (!spec) return null;
  if (!model) return <div className="section"><div className="section-head">Start pose</div><div className="muted">reading the model's joints…</div></div>;
  const home = model.home;
  const q = Array.isArray(spec.q) && spec.q.length === model.joints.length ? spec.q : home;
  const set = (i: number, v: number) => {
    const next = q.slice(); next[i] = v;
    ctx.edit((s: ProjectSpec) => { const r = s.robots.find((x) => x.name === robot); if (r) r.q = next.map((x) => +x.toFixed(4)); return s; }, `${robot}: start pose`, `q:${robot}`);
    setReport(null);
  };
  const check = async () => {
    setChecking(true); setProblem(null);
    try { setReport(await ctx.checkReach(withTuned(ctx.draft, ctx.tuned))); }
    catch (e) { setProblem(e instanceof Error ? e.message : String(e)); } finally { setChecking(false); }
  };
  return (
    <div className="section start-pose" data-testid="start-pose">
      <div className="section-head">Start pose <span className="muted">(q at t = 0: Configure, Start or Reset put it in the run)</span></div>
      <div className="help">The joint positions the robot starts from. {Array.isArray(spec.q) ? "Set in the project." : <>Not set in the project: the model's <i>home</i> pose (shown), the same as the robot's joints all in the middle of their range where the model gives none.</>} Each slider spans the joint's limits.</div>
      {model.joints.map((j, i) => {
        const lo = model.lower[i] ?? -FALLBACK, hi = model.upper[i] ?? FALLBACK;
        return (
          <div className="row joint-slider" key={j}>
            <span className="out-name" title={`${j}: ${fmt(lo)} … ${fmt(hi)} rad`}>{j.replace(/^.*_joint/, "joint ")}</span>
            <input type="range" min={lo} max={hi} step={(hi - lo) / 400} value={q[i] ?? 0} data-testid={`start-q-${i}`} aria-label={`start position of ${j}`} onChange={(e) => set(i, Number(e.target.value))} />
            <span className="num-out" data-testid={`start-q-value-${i}`}>{fmt(q[i] ?? 0)}</span>
          </div>
        );
      })}
      <div className="buttons">
        <button className="small" disabled={!Array.isArray(spec.q)} onClick={() => { ctx.edit((s) => { const r = s.robots.find((x) => x.name === robot); if (r) r.q = null; return s; }, `${robot}: start pose = the model's home`); setReport(null); }} data-testid="start-home">use the model's home</button>
        <button className="small primary" onClick={check} disabled={checking} data-testid="check-reach" title="run the draft off-line from this pose: does every task reach its target?">{checking ? "checking…" : "Check reachability"}</button>
      </div>
      {problem && <div className="error" role="alert">{problem}</div>}
      {report && <ReachResult report={report} />}
      <div className="muted">Start checks it too when the start pose changed. <Term term="priority">Priorities</Term> decide which task gives way when not all can be met.</div>
    </div>
  );
}
