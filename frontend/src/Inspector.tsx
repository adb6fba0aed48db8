// The inspector: the selected element's definition (draft, from the JSON Schema) and,
// for a running constraint-controller, live tuning of Kp, weights, activation, setpoint.
import { useEffect, useMemo, useRef, useState } from "react";
import { api, type CcSpec, type ProjectSpec, type SolverEntry } from "./api";
import { buildFields, CUSTOM_CHAIN, featuresOf, nameInUse, type AddKind } from "./AddDialog";
import { same } from "./draft";
import { fieldPath, fieldsFromSchema, Form, formValues, parseForm, type FieldDef, type FormValues } from "./forms";
import { LiveNumber } from "./LiveNumber";
import { StartPose } from "./StartPose";
import { StartPanel } from "./StartPanel";
import { Term } from "./glossary";
import { JointWeights } from "./JointWeights";
import type { StudioContext } from "./App";

export interface Selection { kind: AddKind | "solver"; name: string }

const KIND_TERMS: Record<string, string> = { frame: "object frame", vkc: "vkc", cc: "cc", object: "scene", robot: "scene" };
const KIND_LABELS: Record<string, string> = { frame: "object frame", vkc: "VKC", cc: "CC", object: "object", robot: "robot" };

const LISTS = { robot: "robots", object: "objects", frame: "object_frames", vkc: "virtual_kinematic_chains", cc: "constraint_controllers" } as const;

function fmt(v: unknown): string {
  if (Array.isArray(v)) return v.map((x) => fmt(x)).join(", ");
  if (typeof v === "number") return Number.isInteger(v) ? String(v) : Math.abs(v) < 1e-3 ? v.toExponential(2) : String(+v.toPrecision(4));
  return v === undefined || v === null ? "—" : String(v);
}
function first(v: unknown, fallback: number): number { return Array.isArray(v) ? Number(v[0]) : typeof v === "number" ? v : fallback; }

export function Inspector({ ctx, selection, select }: { ctx: StudioContext; selection: Selection | null; select: (s: Selection | null) => void }) {
  if (!selection) return <StartPanel ctx={ctx} />;
  if (selection.kind === "solver") return <SolverInspector ctx={ctx} />;
  const list = LISTS[selection.kind];
  const item = (ctx.draft[list] as { name: string }[]).find((i) => i.name === selection.name);
  if (!item) return <div className="empty">{selection.name} is not in the draft (undone?).</div>;
  return (
    <div data-testid="inspector">
      <h3>{selection.name} <span className="muted"><Term term={KIND_TERMS[selection.kind] ?? selection.kind}>{KIND_LABELS[selection.kind]}</Term></span></h3>
      {selection.kind === "cc" && <LiveTuning ctx={ctx} cc={item as CcSpec} />}
      {selection.kind === "vkc" && <FeatureValues ctx={ctx} vkc={selection.name} />}
      {selection.kind === "frame" && <LiveOffset ctx={ctx} name={selection.name} />}
      {selection.kind === "robot" && <JointWeights ctx={ctx} robot={selection.name} />}
      {selection.kind === "robot" && <StartPose ctx={ctx} robot={selection.name} />}
      <Definition key={`${selection.kind}:${selection.name}`} ctx={ctx} kind={selection.kind} item={item as Record<string, unknown>} select={select} />
    </div>
  );
}

function Definition({ ctx, kind, item, select }: { ctx: StudioContext; kind: AddKind; item: Record<string, unknown>; select: (s: Selection | null) => void }) {
  const list = LISTS[kind];
  const [values, setValues] = useState<FormValues>({});
  const fields = useMemo(() => buildFields(kind, ctx, values), [kind, ctx, values]);
  const [errors, setErrors] = useState<Record<string, string>>({});
  const original = useRef<string>("");
  // whether the person changed a field since the values were read from the draft: leaving
  // the form (blur) commits only then, so a value shown rounded is not written back
  const dirty = useRef(false);
  useEffect(() => {
    const v = formValues(buildFields(kind, ctx, formValues(buildFields(kind, ctx, {}), item)), item);
    for (const generator of ["trajectory", "motion"]) {
      const traj = item[generator] as Record<string, unknown> | undefined | null;
      if (traj) for (const [k, x] of Object.entries(traj)) v[`${generator}.${k}`] = Array.isArray(x) ? x.join(", ") : String(x);
    }
    setValues(v); original.current = JSON.stringify(item); dirty.current = false;
  }, [JSON.stringify(item)]); // eslint-disable-line react-hooks/exhaustive-deps

  // the latest values, for commits scheduled from an onChange (whose closure holds the old ones)
  const latest = useRef(values);
  latest.current = values;
  const commit = () => {
    if (!dirty.current) return;
    const { value, errors: found } = parseForm(fields, latest.current);
    setErrors(found);
    if (Object.keys(found).length) return;
    const merged: Record<string, unknown> = { ...item, ...value };
    for (const f of fields) if (!(fieldPath(f)[0] in value) && (!f.key.includes(".") || f.path)) delete merged[fieldPath(f)[0]];
    for (const generator of ["trajectory", "motion"]) {
      const now = value[generator] as Record<string, unknown> | undefined, before = item[generator] as Record<string, unknown> | undefined | null;
      if (!now?.type) delete merged[generator];
      else if (before && before.type === now.type) merged[generator] = { ...before, ...now }; // keys the form does not show (ramp_time) stay
    }
    if ((kind === "object" || kind === "vkc") && item.parameters) { // parameters the form does not show stay
      const shown = new Set(fields.filter((f) => f.key.startsWith("parameters.")).map((f) => f.key.slice(11)));
      const kept = Object.fromEntries(Object.entries(item.parameters as Record<string, unknown>).filter(([k]) => !shown.has(k)));
      merged.parameters = { ...kept, ...((value.parameters as Record<string, unknown> | undefined) ?? {}) };
    }
    if (kind === "vkc") { // a custom chain has joints (and maybe a tip), a ready chain neither
      if (merged.chain === CUSTOM_CHAIN) { if (Object.keys((merged.parameters as object | undefined) ?? {}).length) delete merged.parameters; if (!value.tip) delete merged.tip; }
      else { delete merged.joints; delete merged.tip; }
    }
    const taken = nameInUse(ctx.draft, kind, item.name as string, merged.name as string);
    if (taken) { setErrors({ ...found, name: taken }); return; } // refused at the field: the draft keeps one element per name
    if (same(merged, item)) { dirty.current = false; return; }
    dirty.current = false;
    const name = item.name as string;
    ctx.edit((spec: ProjectSpec) => {
      const arr = spec[list] as Record<string, unknown>[];
      const i = arr.findIndex((x) => x.name === name);
      arr[i] = merged;
      if (merged.name !== name) rename(spec, kind, name, merged.name as string);
      return spec;
    }, `changed ${kind} ${name}`);
    if (merged.name !== name) select({ kind, name: merged.name as string });
    const newName = merged.name as string;
    const inRun = (ctx.running?.[list] as { name: string }[] | undefined)?.some((x) => x.name === name);
    if (newName !== name && inRun && (kind === "frame" || kind === "vkc" || kind === "cc")) {
      // a rename changes no behaviour: applied to the running session at once, the run goes on
      ctx.renameLive(kind, name, newName).catch(() => undefined);
    }
    const runningBody = kind === "robot" || kind === "object" ? (ctx.running?.[list] as { name: string; model: string; base?: unknown }[] | undefined)?.find((b) => b.name === name) : undefined;
    if (runningBody && merged.name === name && runningBody.model === merged.model && !same(runningBody.base ?? {}, merged.base ?? {})) {
      // a base pose moves the running body at once (the loops close again); the 3D view follows
      api("PUT", `/api/scene/${list}/${encodeURIComponent(name)}/base`, merged.base ?? {}).then(() => { ctx.log("info", `${name}: pose changed live`); return ctx.refreshRunning(); }).catch((e) => ctx.log("error", `${name}: ${e.message ?? e}`));
    }
    const runningFrame = ctx.running?.object_frames.find((f) => f.name === name);
    if (kind === "frame" && runningFrame && runningFrame.body === merged.body && runningFrame.segment === merged.segment && merged.name === name && !same(runningFrame.offset, merged.offset)) {
      // an offset moves the running frame at once (no rebuild); the 3D view follows
      api("PUT", `/api/scene/object-frames/${encodeURIComponent(name)}/offset`, merged.offset ?? {}).then(() => { ctx.log("info", `${name}: offset changed live`); return ctx.refreshRunning(); }).catch((e) => ctx.log("error", `${name}: ${e.message ?? e}`));
    }
  };
  const remove = () => {
    const name = item.name as string;
    ctx.edit((spec) => { (spec[list] as unknown[]) = (spec[list] as { name: string }[]).filter((x) => x.name !== name); return spec; }, `removed ${kind} ${name}`);
    select(null);
  };
  return (
    <div className="section" onBlur={commit} onKeyDown={(e) => { if (e.key === "Enter") commit(); }} onChange={() => undefined}>
      <div className="section-head">Definition <span className="muted">(draft — Configure to run, Save to keep)</span></div>
      <Form fields={fields} values={values} errors={errors} idPrefix={`edit-${kind}`} onChange={(k, v) => {
        setValues((old) => (latest.current = { ...old, [k]: v }));
        dirty.current = true;
        const field = fields.find((f) => f.key === k);
        if (field) {
          const r = parseForm([field], { [k]: v });
          const message = r.errors[k] ?? (k === "name" && typeof v === "string" ? nameInUse(ctx.draft, kind, item.name as string, v.trim()) : null);
          setErrors((e) => { const n = { ...e }; if (message) n[k] = message; else delete n[k]; return n; });
        }
        // a choice (check box, select, a searched option) commits at once; typed text and the
        // joint table on leaving them (blur) or Enter
        if ((typeof v !== "string" && field?.kind !== "joints") || field?.kind === "select" || field?.kind === "search") window.setTimeout(commit, 0);
      }} />
      <div className="buttons"><button className="danger small" onClick={remove}>Remove from the draft</button></div>
    </div>
  );
}

/** A rename changes only names: references follow (the run is not restarted until Configure). */
function rename(spec: ProjectSpec, kind: AddKind, from: string, to: string): void {
  if (kind === "frame") for (const v of spec.virtual_kinematic_chains) { if (v.o1 === from) v.o1 = to; if (v.o2 === from) v.o2 = to; }
  if (kind === "vkc") for (const c of spec.constraint_controllers) if (c.vkc === from) c.vkc = to;
  if (kind === "robot" || kind === "object") for (const f of spec.object_frames) if (f.body === from) f.body = to;
}

function FeatureValues({ ctx, vkc }: { ctx: StudioContext; vkc: string }) {
  const values = ctx.live.frame?.features[vkc];
  const names = featuresOf(ctx, vkc);
  const joints = ctx.draft.virtual_kinematic_chains.find((v) => v.name === vkc)?.joints;
  const units: Record<string, string> = Array.isArray(joints) ? Object.fromEntries((joints as { name: string; kind: string }[]).map((j) => [j.name, j.kind === "rotation" ? "rad" : "m"])) : {};
  return (
    <div className="section" data-testid="feature-values">
      <div className="section-head"><Term term="feature coordinates">Feature coordinates χf</Term> (live)</div>
      {values ? <table className="values"><tbody>{names.map((n, i) => <tr key={n} data-testid={`feature-${n}`}><td>{n}</td><td>{fmt(values[i])}</td><td className="hint">{units[n] ?? ""}</td></tr>)}</tbody></table> : <div className="muted">not in the running session</div>}
    </div>
  );
}

function LiveTuning({ ctx, cc }: { ctx: StudioContext; cc: CcSpec }) {
  const task = ctx.live.frame?.tasks[cc.name];
  const runningSpec = ctx.running?.constraint_controllers.find((c) => c.name === cc.name);
  const savedSpec = ctx.saved?.constraint_controllers.find((c) => c.name === cc.name);
  const liveKp = first(runningSpec?.kp, 1);
  const [kp, setKp] = useState(liveKp);
  // bounds of the live fields: the schema's, with the engine's extra ones (forms.tsx)
  const liveField = (key: string, label: string): FieldDef => ({ ...(fieldsFromSchema(ctx.schema, "CCSpec").find((f) => f.key === key) ?? { key, kind: "number", min: 0 }), label, kind: "number" });
  const [setpoint, setSetpoint] = useState<string>("");
  const [error, setError] = useState<string | null>(null);
  const pending = useRef<number | null>(null);
  const dragging = useRef(false);
  useEffect(() => { if (!dragging.current) setKp(liveKp); }, [liveKp]);
  const outputs = ctx.live.hello?.tasks[cc.name] ?? cc.outputs ?? [];
  if (!runningSpec || !task) return <div className="section"><div className="section-head">Live tuning</div><div className="muted">Not in the running session yet: Configure or Start.</div></div>;

  const sendKp = (value: number) => {
    setKp(value);
    if (pending.current !== null) window.clearTimeout(pending.current);
    pending.current = window.setTimeout(() => { pending.current = null; ctx.patchTask(cc.name, { kp: value }).then(() => setError(null)).catch((e) => setError(String(e.message ?? e))); }, 80);
  };
  const hold = () => {
    const v = setpoint.split(/[\s,;]+/).filter(Boolean).map(Number);
    if (v.length !== outputs.length || !v.every(Number.isFinite)) { setError(`the setpoint needs ${outputs.length} numbers (not sent)`); return; }
    ctx.patchTask(cc.name, { setpoint: v }).then(() => setError(null)).catch((e) => setError(String(e.message ?? e)));
  };
  const max = Math.max(20, Math.ceil(liveKp * 2));
  return (
    <div className="section live-section" data-testid="live-tuning">
      <div className="section-head">Live tuning <span className="muted">(the running session, next tick)</span></div>
      <div className="field"><label htmlFor="live-kp">Kp [1/s]</label>
        <div className="control row">
          <input id="live-kp" type="range" min={0} max={max} step={0.1} value={kp} data-testid="kp-slider"
            onPointerDown={() => { dragging.current = true; }} onPointerUp={() => { dragging.current = false; }}
            onChange={(e) => sendKp(Number(e.target.value))} />
          <LiveNumber id="live-kp-field" value={kp} field={liveField("kp", "Kp")} testId="kp-field" send={(v) => { setKp(v); return ctx.patchTask(cc.name, { kp: v }); }} />
        </div>
      </div>
      <div className="field"><label htmlFor="live-w">weight</label>
        <div className="control row"><LiveNumber id="live-w" value={first(runningSpec.weights, 1)} field={liveField("weights", "weight")} testId="weight-field" send={(v) => ctx.patchTask(cc.name, { weights: v })} />
          <label className="inline"><input type="checkbox" checked={task.active} onChange={(e) => ctx.patchTask(cc.name, { active: e.target.checked }).catch(() => undefined)} /> active</label>
        </div>
      </div>
      <SetpointSliders ctx={ctx} cc={cc.name} outputs={outputs} yd={task.yd} setError={setError} />
      <div className="field"><label htmlFor="live-sp">setpoint</label>
        <div className="control row"><input id="live-sp" type="text" placeholder={task.yd.map((v) => v.toFixed(3)).join(", ")} value={setpoint} onChange={(e) => setSetpoint(e.target.value)} onKeyDown={(e) => { if (e.key === "Enter") hold(); }} data-testid="setpoint-field" />
          <button className="small" onClick={hold}>hold</button>
        </div>
      </div>
      {error && <div className="error" role="alert">{error}</div>}
      <table className="values three"><thead><tr><th></th><th>file</th><th>draft</th><th>live</th></tr></thead><tbody>
        {(["kp", "weights", "active"] as const).map((f) => <tr key={f} className={ctx.tuned[cc.name]?.[f] !== undefined ? "tuned" : ""}><td>{f}</td><td>{fmt(savedSpec?.[f])}</td><td>{fmt(cc[f])}</td><td data-testid={`live-${f}`}>{fmt(runningSpec[f])}</td></tr>)}
      </tbody></table>
      <div className="buttons">
        <button className="small" disabled={!ctx.tuned[cc.name]} onClick={() => ctx.patchTask(cc.name, { kp: cc.kp ?? 1, weights: cc.weights ?? 1, active: cc.active ?? false }).catch(() => undefined)}>revert to draft</button>
        <button className="small primary" disabled={!ctx.tuned[cc.name]} data-testid="save-default" onClick={() => ctx.saveAsDefault(cc.name)}>save as default</button>
      </div>
      <table className="values"><thead><tr><th>output</th><th>y</th><th>yd</th><th>e</th></tr></thead><tbody>
        {outputs.map((o, i) => <tr key={o}><td>{o}</td><td>{fmt(task.y[i])}</td><td>{fmt(task.yd[i])}</td><td>{fmt(task.e[i])}</td></tr>)}
      </tbody></table>
    </div>
  );
}

/** The half-width of a setpoint slider: ±0.25 m for lengths, ±1 rad for angles and joints. */
function sliderSpan(output: string): number { return ["x", "y", "z", "r", "distance", "d"].includes(output) ? 0.25 : 1.0; }

/** One slider per output of a CC: moving one holds all outputs at the sliders' values
 * (PATCH setpoint, next tick); the range is centred on yd when the panel opened. */
function SetpointSliders({ ctx, cc, outputs, yd, setError }: { ctx: StudioContext; cc: string; outputs: string[]; yd: number[]; setError: (e: string | null) => void }) {
  const [values, setValues] = useState<number[] | null>(null);
  const centre = useRef<number[] | null>(null);
  const pending = useRef<number | null>(null);
  if (!centre.current || centre.current.length !== outputs.length) centre.current = outputs.map((_, i) => +(yd[i] ?? 0).toFixed(3));
  const shown = values && values.length === outputs.length ? values : outputs.map((_, i) => yd[i] ?? 0);
  const move = (i: number, v: number) => {
    const next = shown.slice(); next[i] = v; setValues(next);
    if (pending.current !== null) window.clearTimeout(pending.current);
    pending.current = window.setTimeout(() => { pending.current = null; ctx.patchTask(cc, { setpoint: next }).then(() => setError(null)).catch((e) => setError(String(e.message ?? e))); }, 80);
  };
  return (
    <div className="field setpoints"><label>setpoint per output <span className="hint">holds yd (replaces the trajectory)</span></label>
      <div className="control">
        {outputs.map((o, i) => {
          const span = sliderSpan(o), c = centre.current?.[i] ?? 0;
          return (
            <div className="row" key={o}>
              <span className="out-name" title={o}>{o}</span>
              <input type="range" min={+(c - span).toFixed(4)} max={+(c + span).toFixed(4)} step={span / 200} value={shown[i]} data-testid={`setpoint-slider-${i}`} aria-label={`setpoint of ${o}`}
                onChange={(e) => move(i, Number(e.target.value))} />
              <span className="num-out" data-testid={`setpoint-value-${i}`}>{fmt(shown[i])}</span>
            </div>
          );
        })}
      </div>
    </div>
  );
}

/** The solver types the engine offers, read once from its registry (a solver added there
 * is listed here with no edit of the studio). */
let solverList: Promise<SolverEntry[]> | null = null;
function useSolvers(): SolverEntry[] | null {
  const [solvers, setSolvers] = useState<SolverEntry[] | null>(null);
  useEffect(() => {
    let alive = true;
    solverList ??= api<SolverEntry[]>("GET", "/api/project/solvers").catch((e) => { solverList = null; throw e; });
    solverList.then((list) => { if (alive) setSolvers(list); }).catch(() => undefined);
    return () => { alive = false; };
  }, []);
  return solvers;
}

function supportsText(solver: SolverEntry): string {
  const kept = [solver.joint_velocity_bounds && "joint limits", solver.inequalities && "range outputs and collision pairs"].filter(Boolean);
  return kept.length ? `It keeps ${kept.join(" and ")}.` : "It keeps no joint limits and no inequalities (outside its range an output is pulled to the nearest bound).";
}

function SolverInspector({ ctx }: { ctx: StudioContext }) {
  const type = ctx.draft.solver.type ?? "wdls";
  const solvers = useSolvers();
  const names = solvers ? solvers.map((s) => s.name) : [type];
  if (!names.includes(type)) names.push(type);
  const chosen = solvers?.find((s) => s.name === type);
  const priorities = chosen?.priorities ?? ctx.catalog?.solvers?.[type];
  return (
    <div data-testid="inspector">
      <h3>{ctx.draft.solver.name} <span className="muted">solver</span></h3>
      <div className="field"><label htmlFor="solver-type">type</label>
        <div className="control"><select id="solver-type" data-testid="solver-type" data-loaded={solvers ? "true" : "false"} value={type} onChange={(e) => ctx.edit((s) => { s.solver.type = e.target.value; s.solver.options = {}; return s; }, `solver type ${e.target.value}`)}>
          {names.map((t) => <option key={t}>{t}</option>)}</select>
          <div className="help" data-testid="solver-summary">{chosen ? `${chosen.summary} ${supportsText(chosen)}` : solvers ? "unknown to this engine" : ""}</div></div>
      </div>
      {priorities && <div className="field" data-testid="solver-priorities"><label>priorities</label>
        <div className="control"><b>{priorities}</b><div className="help">{priorities === "strict" ? "a lower priority level never disturbs a higher one (it works in their null space)" : "below level 1 the levels trade off by their weights: a lower level can disturb a higher one"}</div></div></div>}
    </div>
  );
}

function LiveOffset({ ctx, name }: { ctx: StudioContext; name: string }) {
  const run = ctx.running?.object_frames.find((f) => f.name === name);
  const draft = ctx.draft.object_frames.find((f) => f.name === name);
  if (!run) return <div className="section"><div className="section-head">In the session</div><div className="muted">not running yet: Configure or Start</div></div>;
  const differs = !same(run.offset ?? {}, draft?.offset ?? {});
  return (
    <div className="section live-section">
      <div className="section-head">Offset in the session <span className="muted">(drag the gizmo in the 3D view: the draft follows)</span></div>
      <table className="values"><tbody>
        <tr><td>xyz [m]</td><td>{fmt(run.offset?.xyz ?? [0, 0, 0])}</td></tr>
        <tr><td>rpy [rad]</td><td>{fmt(run.offset?.rpy ?? [0, 0, 0])}</td></tr>
      </tbody></table>
      {differs && <div className="buttons"><button className="small primary" onClick={() => ctx.edit((spec) => { const f = spec.object_frames.find((x) => x.name === name); if (f) f.offset = run.offset; return spec; }, `${name}: offset from the 3D view`)}>use in the draft</button></div>}
    </div>
  );
}
