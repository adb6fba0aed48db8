// The "Teach" workspace: step mode (one tick at a time) and what the tick computed for the
// selected task — χf, Jf, y, yd, ẏ°d, its rows of A and Wy, every priority level's
// contribution to q̇, the null-space check and the loop closure — from GET
// /api/teaching/tick. Every symbol is a <Term> into the glossary. Also the switch for the
// VKC chains in the 3D view and the guided tutorials.
import { tickCsv } from "./csv";
import { useCallback, useEffect, useState, type ReactNode } from "react";
import { api, ApiError, type RunStatus } from "../api";
import { Term } from "../glossary";
import type { WorkspaceProps } from "../workspaces";
import { runState, useLive } from "../store";
import { Bar, Matrix, jointGroups } from "./matrix";
import { TUTORIALS, resumeTutorial, startTutorial } from "./tutorials";
import { fmt, shortJoint, type Num, type TeachingTick } from "./types";

/** Short column labels of the stacked joints: the common prefix dropped ("panda_joint1" → q1). */
export function jointLabels(joints: string[]): string[] {
  const short = joints.map(shortJoint);
  if (short.length < 2) return short;
  let prefix = short[0];
  for (const s of short) while (!s.startsWith(prefix)) prefix = prefix.slice(0, -1);
  const rest = short.map((s) => s.slice(prefix.length));
  return rest.every((r) => /^\d+$/.test(r)) ? rest.map((r) => `q${r}`) : short;
}

function Card({ title, children, testid }: { title: ReactNode; children: ReactNode; testid?: string }) {
  return <section className="teach-card" data-testid={testid}><h4>{title}</h4>{children}</section>;
}

export function TeachWorkspace({ ctx }: WorkspaceProps) {
  const live = ctx.live;
  useLive(live);
  const frame = live.frame;
  const tasks = live.hello ? Object.keys(live.hello.tasks) : ctx.running?.constraint_controllers.map((c) => c.name) ?? [];
  const [task, setTask] = useState<string>("");
  const shown = task && tasks.includes(task) ? task : tasks[0] ?? "";
  const [data, setData] = useState<TeachingTick | null>(null);
  const [problem, setProblem] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  const [chains, setChains] = useState(false);
  const [chainsNote, setChainsNote] = useState<string | null>(null);

  useEffect(() => { resumeTutorial(live); }, [live]);

  const load = useCallback(async (name: string) => {
    if (!name) return;
    try {
      const tick = await api<TeachingTick>("GET", `/api/teaching/tick?task=${encodeURIComponent(name)}`);
      setData(tick); setProblem(null);
    } catch (e) {
      setProblem(e instanceof ApiError ? e.message : String(e));
      if (!(e instanceof ApiError && e.status === 409)) setData(null);
    }
  }, []);

  // reload when the task changes and whenever the session made a tick while not running
  const steps = frame?.steps ?? -1;
  const state = runState(frame);
  useEffect(() => { if (state !== "running") void load(shown); }, [shown, steps, state, load]);

  const step = async () => {
    setBusy(true);
    try {
      const status = await api<RunStatus>("POST", "/api/run/step", { count: 1 });
      ctx.log("info", `step: tick ${status.steps} at t = ${status.time.toFixed(3)} s`);
      await load(shown);
    } catch (e) { setProblem(e instanceof ApiError ? e.message : String(e)); } finally { setBusy(false); }
  };
  const pause = async () => {
    try { await api("POST", "/api/run/pause"); } catch (e) { setProblem(e instanceof ApiError ? e.message : String(e)); }
  };

  // the VKC chains in the 3D view (PUT /api/studio/viewer, served by the 3D view's back end)
  useEffect(() => {
    api<{ show_vkc_chains?: boolean }>("GET", "/api/studio/viewer")
      .then((v) => setChains(Boolean(v?.show_vkc_chains)))
      .catch(() => undefined);
  }, []);
  const toggleChains = async (on: boolean) => {
    setChains(on);
    try {
      await api("PUT", "/api/studio/viewer", { show_vkc_chains: on });
      setChainsNote(on ? "the 3D view (Scene & tasks) draws each VKC's virtual joints between its object frames" : null);
    } catch (e) {
      setChains(false);
      setChainsNote(e instanceof ApiError && (e.status === 404 || e.status === 405)
        ? "this server's 3D view cannot draw the VKC chains yet"
        : `the 3D view did not take it: ${e instanceof Error ? e.message : String(e)}`);
    }
  };

  return (
    <div className="teach" data-testid="teach">
      <div className="teach-bar-top">
        <button className="primary" onClick={step} disabled={busy} data-testid="teach-step" title="one control tick, then paused">▸ Step 1 tick</button>
        {state === "running" && <button onClick={pause} data-testid="teach-pause">❚❚ Pause</button>}
        <label className="inline"><Term term="task">task</Term>
          <select value={shown} onChange={(e) => setTask(e.target.value)} data-testid="teach-task">{tasks.map((t) => <option key={t}>{t}</option>)}</select>
        </label>
        {data && <span className="teach-info" data-testid="teach-info">
          <Term term="tick">tick</Term> {data.tick + 1} (t = {data.time.toFixed(3)} s), <Term term="solver">solver</Term> {data.solver}{data.stale ? " — the skills stand still: no tick was solved since" : ""}
        </span>}
        {data && <button className="small" onClick={() => { const a = document.createElement("a"); a.href = "data:text/csv;charset=utf-8," + encodeURIComponent(tickCsv(data)); a.download = `teach-tick-${data.tick + 1}-${data.task.name}.csv`; a.click(); }} data-testid="teach-csv" title="the numbers of this step (every table) as a CSV file">CSV</button>}
        <span className="spacer" />
        <label className="inline" title="draw each VKC's chain of virtual joints in the 3D view">
          <input type="checkbox" checked={chains} onChange={(e) => void toggleChains(e.target.checked)} data-testid="teach-chains" /> show <Term term="vkc">VKC</Term> chains in 3D
        </label>
      </div>
      {chainsNote && <div className="teach-note" data-testid="teach-chains-note">{chainsNote}</div>}
      {state === "running" && <div className="teach-note" data-testid="teach-running">The session runs in real time; the tables show the last tick inspected. Pause, or press Step 1 tick, to inspect the tick that is current.</div>}
      {problem && state !== "running" && <div className="teach-note warn" data-testid="teach-problem">{problem}</div>}
      <div className="teach-layout">
        <div className="teach-cards">
          {!data && <p className="empty">Press <b>Step 1 tick</b>: the studio runs one control tick and shows what it computed.</p>}
          {data && <TickView data={data} />}
        </div>
        <TutorialList ctx={ctx} />
      </div>
    </div>
  );
}

function TickView({ data }: { data: TeachingTick }) {
  const t = data.task;
  const joints = jointLabels(data.joints);
  const jointHeads = joints.map((j, i) => <span key={i} title={`${data.joints[i]} [${data.joint_units[i]}]`}>{j}</span>);
  const groups = jointGroups(data.joints);
  const level = data.levels[t.level];
  const [start, stop] = t.level_rows;
  const outputUnit = (i: number) => t.output_units[i];
  const rateUnit = (i: number) => `${outputUnit(i)}/s`;
  const jointUnit = data.joint_units.every((u) => u === data.joint_units[0]) ? data.joint_units[0] ?? "rad" : "[q]";
  /** A maps q̇ to ẏ: [unit of y] per [unit of q] */
  const aUnit = (i: number) => `${outputUnit(i)}/${jointUnit}`;
  const columns: [ReactNode, Num[], (i: number) => string][] = [
    [<><Term term="output">y</Term></>, t.y, outputUnit],
    [<><Term term="desired value">yd</Term></>, t.yd, outputUnit],
    [<><Term term="desired value">ẏd</Term></>, t.yd_dot, rateUnit],
    [<>yd − y</>, t.error, outputUnit],
    [<><Term term="ydot desired">ẏ°d</Term></>, t.ydot_desired, rateUnit],
    [<><Term term="wy">Wy</Term></>, t.wy, () => ""],
  ];
  const scale = Math.max(1e-12, ...data.qdot_sum.map((v) => Math.abs(v ?? 0)), ...data.levels.flatMap((l) => l.delta_qdot.map((v) => Math.abs(v ?? 0))));
  return (
    <>
      {t.vkc && (
        <Card title={<><Term term="vkc">VKC</Term> {t.vkc}: <Term term="feature coordinates">feature coordinates χf</Term></>} testid="teach-vkc">
          <Matrix testid="teach-chi" corner="χf" rows={t.feature_names} cols={["value"]} values={t.chi_f.map((v) => [v])} rowUnits={t.feature_units} />
          <Matrix testid="teach-jf" caption={<><Term term="jf">Jf</Term> (twist of o2 w.r.t. o1, in o2, per unit χ̇f)</>} corner="row \ χ̇f" rows={t.Jf_rows.map((r, i) => `${r} [${i < 3 ? "m/s" : "rad/s"}]`)} cols={t.feature_names} values={t.Jf} />
          {t.closure && <p className="teach-closure" data-testid="teach-closure">
            <Term term="loop closure">loop closure</Term> T(χf) = T_o1_o2(q): residual ‖log6(T(χf)⁻¹ T_o1_o2)‖ = <b data-testid="teach-residual">{t.closure.residual.toExponential(2)}</b> after {t.closure.iterations} Newton iteration(s){t.closure.near_singular ? <span className="error"> — near a chain singularity (damped Jf⁻¹)</span> : null}
          </p>}
        </Card>
      )}
      <Card title={<><Term term="cc">CC</Term> {t.name}, <Term term="priority">priority</Term> {t.priority}: ẏ°d = ẏd + <Term term="kp">Kp</Term> (yd − y)</>} testid="teach-cc-card">
        <Matrix testid="teach-cc" corner="output" rows={t.outputs.map((o, i) => t.output_kinds[i] === "range" ? <>{o} <Term term="range output">(range)</Term></> : o)}
          cols={columns.map((c) => c[0])} values={t.outputs.map((_, i) => columns.map((c) => c[1][i]))} rowUnits={t.outputs.map((_, i) => `${outputUnit(i)}, ${rateUnit(i)}`)} />
      </Card>
      <Card title={<>Its rows of <Term term="a">A</Term> = Cq + Cf <Term term="h">H</Term> (level {t.level + 1}, rows {start + 1}–{stop}): ẏ = A q̇</>} testid="teach-a-card">
        <Matrix testid="teach-a" corner="output \ joint" rows={t.outputs} cols={jointHeads} groups={groups} values={t.A} rowUnits={t.outputs.map((_, i) => aUnit(i))} />
      </Card>
      <Card title={<>What each priority level contributed to q̇: <Term term="contribution">Δq̇_k</Term> [rad/s]</>} testid="teach-contrib-card">
        <table className="teach-matrix teach-contrib" data-testid="teach-contrib">
          <thead><tr><th className="corner">joint</th>{data.levels.map((l) => <th key={l.index} className={l.index === t.level ? "current" : ""}>level {l.index + 1}<div className="muted">{l.rows.length} row(s), priority {l.priority}</div></th>)}<th>Σ Δq̇_k</th><th>q̇ of the tick</th><th>unit</th><th><Term term="wq">Wq</Term></th></tr></thead>
          <tbody>
            {data.joints.map((_, j) => (
              <tr key={j}>
                <th className="rowlabel" title={data.joints[j]}>{groups.length > 1 ? `${data.joints[j].split(".")[0]} ${joints[j]}` : joints[j]}</th>
                {data.levels.map((l) => <td key={l.index} data-cell={`${j},${l.index}`} className={l.index === t.level ? "current" : ""}><Bar v={l.delta_qdot[j]} scale={scale} /><span>{fmt(l.delta_qdot[j])}</span></td>)}
                <td data-cell={`${j},sum`}><Bar v={data.qdot_sum[j]} scale={scale} /><span>{fmt(data.qdot_sum[j])}</span></td>
                <td data-cell={`${j},tick`}>{fmt(data.qdot[j])}</td>
                <td className="unit">{data.joint_units[j]}/s</td>
                <td data-cell={`${j},wq`} data-testid={`teach-wq-${j}`}>{data.wq[j] === null ? "locked" : fmt(data.wq[j])}</td>
              </tr>
            ))}
          </tbody>
        </table>
        <p className="muted" data-testid="teach-sum">Each Δq̇_k is solved by a separate {data.solver} solver with levels 1..k minus levels 1..k−1, on copies of the tick's levels; ‖Σ Δq̇_k − q̇‖ = {data.sum_error.toExponential(2)}.</p>
      </Card>
      <Card title={<>The <Term term="null space">null space</Term> made visible: ‖Ly_h A_h Δq̇_k‖</>} testid="teach-effect-card">
        <Matrix testid="teach-effect" corner="Δq̇ of \ on level" rows={data.levels.map((l) => `level ${l.index + 1}`)} cols={data.levels.map((l) => `level ${l.index + 1}`)}
          values={data.effect} cellClass={(r, c) => (c < r ? "should-vanish" : c === r ? "own" : "")} />
        <p className="muted">Row k: how much level k's contribution changes the weighted output velocities of level h (equality rows; a <Term term="range output">range output</Term> asks nothing inside its range). Left of the diagonal (shaded): the higher levels — ≈ 0 when level k works in their null space. Diagonal: what level k achieves itself.</p>
      </Card>
      {level && (
        <Card title={<>Level {t.level + 1}: the stacked rows (<Term term="ydot desired">ẏ°d</Term>, <Term term="wy">Wy</Term>, achieved A q̇)</>} testid="teach-level-card">
          <Matrix testid="teach-level" corner="row" rows={level.rows.map((r, i) => level.inequality[i] ? `${r} (≤ ≥)` : r)} cols={["ẏ°d", "Wy", "ẏmin", "ẏmax", "A q̇"]}
            values={level.rows.map((_, i) => [level.ydot[i], level.wy[i], level.inequality[i] ? level.ydot_min[i] : null, level.inequality[i] ? level.ydot_max[i] : null, level.achieved[i]])}
            rowClass={(r) => (r >= start && r < stop ? "current" : "")} />
        </Card>
      )}
      {Object.keys(data.closures).length > 1 && (
        <Card title={<>Every VKC's <Term term="loop closure">loop closure</Term></>} testid="teach-closures">
          <Matrix testid="teach-closures-table" corner="VKC" rows={Object.keys(data.closures)} cols={["residual", "iterations"]} values={Object.values(data.closures).map((c) => [c.residual, c.iterations])} />
        </Card>
      )}
    </>
  );
}

function TutorialList({ ctx }: WorkspaceProps) {
  return (
    <aside className="teach-tutorials" data-testid="tutorials">
      <h4>Guided tutorials</h4>
      {TUTORIALS.map((tut) => (
        <div key={tut.id} className="teach-tutorial">
          <b>{tut.title}</b> <span className="muted">({tut.project})</span>
          <p>{tut.summary}</p>
          <button className="small primary" onClick={() => startTutorial(tut.id, ctx.live)} data-testid={`tutorial-start-${tut.id}`}>Start the tutorial</button>
        </div>
      ))}
      <p className="muted">A tutorial's panel stays on screen in every workspace; the place to act is outlined.</p>
    </aside>
  );
}
