// The collisions workspace: the project's collision pairs (docs/collisions.md), a form to
// add one (pick a robot and one of its links or all of them, then an object, another robot
// or the same robot, and its link), remove one, and a live plot of every pair's distance
// with its safety distance. Pairs are edits of the draft like every other element; the plot
// polls GET /api/collisions while the project runs.
import { useEffect, useMemo, useRef, useState } from "react";
import { api, type ProjectSpec } from "../api";
import { Series } from "../live";
import { Plot, type PlotSpec } from "../plots";
import type { WorkspaceProps } from "../workspaces";
import "./collisions.css";

export interface PairSpec {
  name: string; body1: string; link1?: string | null; body2: string; link2?: string | null;
  d_s?: number; d_i?: number; priority?: number; xi?: number; allow?: [string, string][];
}
interface CollisionsState {
  time: number;
  pairs: { name: string; d_s: number; d_i: number; priority: number; distance: number | null }[];
  links: Record<string, string[]>;
}

export function pairsOf(spec: ProjectSpec): PairSpec[] {
  const section = spec.collisions as { pairs?: PairSpec[] } | undefined;
  return section?.pairs ?? [];
}

export function withPairs(spec: ProjectSpec, pairs: PairSpec[]): ProjectSpec {
  const section = (spec.collisions as Record<string, unknown> | undefined) ?? {};
  return { ...spec, collisions: { ...section, pairs } };
}

const WHOLE = "";

export function CollisionsPanel({ ctx }: WorkspaceProps) {
  const draft = ctx.draft;
  const pairs = pairsOf(draft);
  const robots = draft.robots.map((r) => r.name);
  const bodies = [...robots, ...draft.objects.map((o) => o.name)];
  const [state, setState] = useState<CollisionsState | null>(null);
  const [problem, setProblem] = useState<string | null>(null);
  const [form, setForm] = useState({ name: "", body1: robots[0] ?? "", link1: WHOLE, body2: bodies.find((b) => b !== robots[0]) ?? "", link2: WHOLE, d_s: 0.03, d_i: 0.1, priority: 1 });
  const series = useRef(new Series());

  useEffect(() => {
    let stop = false;
    const poll = async () => {
      try {
        const next = await api<CollisionsState>("GET", "/api/collisions");
        if (stop) return;
        setState(next);
        const values: Record<string, number> = {};
        for (const p of next.pairs) if (p.distance !== null) values[p.name] = p.distance;
        series.current.push(next.time, values);
      } catch { /* the server restarts or the project has no pairs yet: try again */ }
    };
    void poll();
    const timer = window.setInterval(poll, 200);
    return () => { stop = true; window.clearInterval(timer); };
  }, []);

  const links = (body: string) => state?.links[body] ?? ctx.bodies[body]?.segments ?? [];
  const plot: PlotSpec = useMemo(() => ({
    id: "collision-distances", title: "Distances of the collision pairs (inside d_i)", unit: "m",
    series: (state?.pairs ?? []).map((p) => ({ label: p.name, col: p.name })),
    source: () => series.current,
    constants: [...new Set((state?.pairs ?? []).map((p) => p.d_s))].map((d) => ({ label: `d_s ${d}`, value: d })),
  }), [state?.pairs.map((p) => `${p.name}:${p.d_s}`).join("|")]); // eslint-disable-line react-hooks/exhaustive-deps

  const add = () => {
    const name = form.name.trim() || `${form.link1 || form.body1}_${form.link2 || form.body2}`;
    if (pairs.some((p) => p.name === name)) { setProblem(`a pair named ${name} exists already`); return; }
    if (!(form.d_i > form.d_s && form.d_s >= 0)) { setProblem("d_i must be greater than d_s ≥ 0"); return; }
    setProblem(null);
    const pair: PairSpec = {
      name, body1: form.body1, body2: form.body2, d_s: form.d_s, d_i: form.d_i, priority: form.priority,
      ...(form.link1 ? { link1: form.link1 } : {}), ...(form.link2 ? { link2: form.link2 } : {}),
    };
    ctx.edit((spec) => withPairs(spec, [...pairsOf(spec), pair]), `add collision pair ${name}`);
    setForm({ ...form, name: "" });
  };
  const remove = (name: string) =>
    ctx.edit((spec) => withPairs(spec, pairsOf(spec).filter((p) => p.name !== name)), `remove collision pair ${name}`);
  const number = (key: "d_s" | "d_i" | "priority") => (
    <input className="num" type="number" step={key === "priority" ? 1 : 0.005} value={form[key]}
      onChange={(e) => setForm({ ...form, [key]: Number(e.target.value) })} data-testid={`pair-${key}`} />
  );
  const distance = (name: string) => state?.pairs.find((p) => p.name === name)?.distance;

  return (
    <div className="library" data-testid="collisions">
      <section className="library-column">
        <h3>Collision pairs</h3>
        <p className="muted">A pair keeps a robot link (or the whole robot) at least d_s from an object, another robot or the robot itself; its constraint is on within d_i, at its priority. Only the QP solvers keep pairs. Configure to run the draft's pairs.</p>
        <table className="library-table">
          <thead><tr><th>pair</th><th>side 1</th><th>side 2</th><th>d_s [m]</th><th>d_i [m]</th><th>priority</th><th>now [m]</th><th /></tr></thead>
          <tbody>
            {pairs.map((p) => {
              const d = distance(p.name);
              return (
                <tr key={p.name} data-testid={`pair-row-${p.name}`}>
                  <td>{p.name}</td><td>{p.body1}{p.link1 ? `/${p.link1}` : " (all links)"}</td>
                  <td>{p.body2}{p.link2 ? `/${p.link2}` : " (all)"}</td>
                  <td>{p.d_s ?? 0.03}</td><td>{p.d_i ?? 0.1}</td><td>{p.priority ?? 1}</td>
                  <td>{d === undefined ? "—" : d === null ? "> d_i" : d.toFixed(4)}</td>
                  <td><button className="small" onClick={() => remove(p.name)} data-testid={`pair-remove-${p.name}`}>Remove</button></td>
                </tr>
              );
            })}
          </tbody>
        </table>
        <h4>Add a pair</h4>
        <div className="collision-form">
          <label>name <input value={form.name} placeholder="(from the links)" onChange={(e) => setForm({ ...form, name: e.target.value })} data-testid="pair-name" /></label>
          <label>robot <select value={form.body1} onChange={(e) => setForm({ ...form, body1: e.target.value, link1: WHOLE })} data-testid="pair-body1">
            {robots.map((r) => <option key={r} value={r}>{r}</option>)}
          </select></label>
          <label>link <select value={form.link1} onChange={(e) => setForm({ ...form, link1: e.target.value })} data-testid="pair-link1">
            <option value={WHOLE}>(all links)</option>{links(form.body1).map((l) => <option key={l} value={l}>{l}</option>)}
          </select></label>
          <label>against <select value={form.body2} onChange={(e) => setForm({ ...form, body2: e.target.value, link2: WHOLE })} data-testid="pair-body2">
            {bodies.map((b) => <option key={b} value={b}>{b === form.body1 ? `${b} (itself)` : b}</option>)}
          </select></label>
          <label>its link <select value={form.link2} onChange={(e) => setForm({ ...form, link2: e.target.value })} data-testid="pair-link2">
            <option value={WHOLE}>(all)</option>{links(form.body2).map((l) => <option key={l} value={l}>{l}</option>)}
          </select></label>
          <label>d_s [m] {number("d_s")}</label>
          <label>d_i [m] {number("d_i")}</label>
          <label>priority {number("priority")}</label>
          <button onClick={add} disabled={!form.body1 || !form.body2} data-testid="pair-add">Add pair</button>
        </div>
        {problem && <p className="error" data-testid="pair-problem">{problem}</p>}
      </section>
      <section className="library-column">
        {state && state.pairs.length ? <Plot spec={plot} paused={false} /> : <p className="muted">No pair in the running project: add one and Configure to plot its distance.</p>}
      </section>
    </div>
  );
}
