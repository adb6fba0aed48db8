// The Sweep workspace: vary values of the draft over many headless runs on Ray (the
// server's sweep service, apart from the live session), watch the rows arrive, compare
// them in a chart and a sortable table, and load a run's values into the draft.
import { useCallback, useEffect, useMemo, useState } from "react";
import { api, ApiError, type Json } from "../api";
import type { WorkspaceProps } from "../workspaces";
import { HeatMap, ObjectivePlot } from "./SweepChart";
import type { ParamDraft, SweepParameterInfo, SweepRow, SweepStatus } from "./types";
import { assignment, blankParam, plannedRuns, withValue } from "./values";
import "./sweep.css";

const MODES: { id: ParamDraft["mode"]; label: string; numeric: boolean }[] = [
  { id: "list", label: "list", numeric: false }, { id: "linear", label: "range", numeric: true },
  { id: "log", label: "log range", numeric: true }, { id: "normal", label: "normal", numeric: true },
  { id: "uniform", label: "uniform", numeric: true },
];

function message(e: unknown): string {
  return e instanceof ApiError ? e.message : e instanceof Error ? e.message : String(e);
}

function bounds(info: SweepParameterInfo): string {
  const parts = [];
  if (info.minimum !== undefined) parts.push(`≥ ${info.minimum}`);
  if (info.exclusiveMinimum !== undefined) parts.push(`> ${info.exclusiveMinimum}`);
  if (info.maximum !== undefined) parts.push(`≤ ${info.maximum}`);
  if (info.exclusiveMaximum !== undefined) parts.push(`< ${info.exclusiveMaximum}`);
  return parts.join(", ");
}

function ParamEditor({ row, index, infos, onChange, onRemove }: { row: ParamDraft; index: number; infos: SweepParameterInfo[]; onChange: (row: ParamDraft) => void; onRemove: () => void }) {
  const info = infos.find((p) => p.name === row.name);
  const numeric = info?.kind === "number" || info?.kind === "integer";
  const field = (key: keyof ParamDraft, label: string) => (
    <label>{label}<input value={row[key]} onChange={(e) => onChange({ ...row, [key]: e.target.value })} data-testid={`sweep-${key}-${index}`} size={7} /></label>
  );
  return (
    <div className="sweep-param" data-testid={`sweep-param-${index}`}>
      <select value={row.name} onChange={(e) => onChange(blankParam(infos.find((p) => p.name === e.target.value)))} data-testid={`sweep-name-${index}`}>
        <option value="">— parameter —</option>
        {infos.map((p) => <option key={p.full} value={p.name}>{p.name}</option>)}
      </select>
      {info && <span className="sweep-meta" data-testid={`sweep-meta-${index}`}>now {JSON.stringify(info.value)}{info.unit ? ` [${info.unit}]` : ""}{bounds(info) ? `, ${bounds(info)}` : ""}</span>}
      <select value={row.mode} onChange={(e) => onChange({ ...row, mode: e.target.value as ParamDraft["mode"] })} data-testid={`sweep-mode-${index}`}>
        {MODES.filter((m) => numeric || !m.numeric).map((m) => <option key={m.id} value={m.id}>{m.label}</option>)}
      </select>
      {row.mode === "list" && field("list", "values")}
      {(row.mode === "linear" || row.mode === "log") && <>{field("lo", "from")}{field("hi", "to")}{field("n", "count")}</>}
      {row.mode === "normal" && <>{field("mu", "mean")}{field("sigma", "σ")}</>}
      {row.mode === "uniform" && <>{field("lo", "from")}{field("hi", "to")}</>}
      <button onClick={onRemove} title="Remove this parameter">✕</button>
    </div>
  );
}

type SortKey = { column: string; ascending: boolean };

function cell(row: SweepRow, column: string): Json {
  if (column === "run") return row.run;
  if (column === "objective") return row.objective;
  if (column === "error") return row.error;
  return column in row.params ? row.params[column] : row.cells[column] ?? "";
}

/** A cell as shown: numbers (also those of results.csv's text) to 5 significant digits. */
function shown(value: Json): string {
  const x = typeof value === "number" ? value : typeof value === "string" && value.trim() !== "" ? Number(value) : NaN;
  return Number.isFinite(x) ? String(Number(x.toPrecision(5))) : String(value ?? "");
}

function compare(a: Json, b: Json): number {
  if (a === null || a === "") return 1;
  if (b === null || b === "") return -1;
  const x = Number(a), y = Number(b);
  return Number.isFinite(x) && Number.isFinite(y) ? x - y : String(a).localeCompare(String(b));
}

function ResultsTable({ status, onLoad }: { status: SweepStatus; onLoad: (row: SweepRow) => void }) {
  const [sort, setSort] = useState<SortKey>({ column: "objective", ascending: true });
  const names = status.parameters.map((p) => p.name);
  const figures = Object.keys(status.rows[0]?.cells ?? {}).filter((c) => c !== "wall_s");
  const columns = ["run", ...names, "objective", ...figures, "error"];
  const rows = [...status.rows].sort((a, b) => (sort.ascending ? 1 : -1) * compare(cell(a, sort.column), cell(b, sort.column)));
  return (
    <table className="sweep-table" data-testid="sweep-table">
      <thead><tr>{columns.map((c) => (
        <th key={c} onClick={() => setSort({ column: c, ascending: sort.column === c ? !sort.ascending : true })} data-testid={`sweep-sort-${c}`}>
          {c}{sort.column === c ? (sort.ascending ? " ▲" : " ▼") : ""}
        </th>))}</tr></thead>
      <tbody>{rows.map((row) => (
        <tr key={row.run} onClick={() => onLoad(row)} className={row.run === status.best?.run ? "best" : row.error ? "failed" : ""} title="Load these values into the draft" data-testid={`sweep-row-${row.run}`}>
          {columns.map((c) => <td key={c}>{shown(cell(row, c))}</td>)}
        </tr>))}</tbody>
    </table>
  );
}

export function SweepWorkspace({ ctx }: WorkspaceProps) {
  const [infos, setInfos] = useState<SweepParameterInfo[]>([]);
  const [params, setParams] = useState<ParamDraft[]>([]);
  const [samples, setSamples] = useState("10");
  const [seed, setSeed] = useState("0");
  const [duration, setDuration] = useState("5");
  const [objective, setObjective] = useState("");
  const [status, setStatus] = useState<SweepStatus | null>(null);
  const [problem, setProblem] = useState<string | null>(null);
  const [notice, setNotice] = useState<string | null>(null);

  useEffect(() => {
    api<{ parameters: SweepParameterInfo[] }>("POST", "/api/sweeps/parameters", { project: ctx.draft })
      .then((r) => setInfos(r.parameters)).catch((e) => setProblem(`the parameters: ${message(e)}`));
  }, [ctx.draft]);
  const running = status?.state === "starting" || status?.state === "running";
  useEffect(() => {
    if (!status || !running) return;
    const timer = window.setInterval(() => {
      api<SweepStatus>("GET", `/api/sweeps/${status.id}`).then(setStatus).catch((e) => setProblem(message(e)));
    }, 500);
    return () => window.clearInterval(timer);
  }, [status?.id, running]); // eslint-disable-line react-hooks/exhaustive-deps

  const random = params.some((p) => p.mode === "normal" || p.mode === "uniform");
  const planned = plannedRuns(params, Number(samples) || 0);
  const start = async () => {
    setProblem(null); setNotice(null);
    let assignments: string[];
    try { assignments = params.map((row) => assignment(row, infos.find((p) => p.name === row.name))); }
    catch (e) { setProblem(message(e)); return; }
    if (!assignments.length) { setProblem("add a parameter to vary"); return; }
    try {
      const body = { project: ctx.draft, params: assignments, duration: Number(duration), seed: Number(seed) || 0, samples: random ? Number(samples) : null, objective: objective.trim() || null };
      setStatus(await api<SweepStatus>("POST", "/api/sweeps", body));
      ctx.log("info", `sweep: ${planned} runs of ${assignments.join(" ")}`);
    } catch (e) { setProblem(message(e)); }
  };
  const cancel = async () => { if (status) setStatus(await api<SweepStatus>("POST", `/api/sweeps/${status.id}/cancel`)); };
  const load = useCallback((row: SweepRow) => {
    if (!status) return;
    ctx.edit((spec) => status.parameters.reduce((s, p) => withValue(s, p.path, row.params[p.name]), spec), `sweep run ${row.run}`);
    const text = status.parameters.map((p) => `${p.name} = ${JSON.stringify(row.params[p.name])}`).join(", ");
    setNotice(`run ${row.run} loaded into the draft: ${text} (Save to keep it)`);
    ctx.log("info", `sweep: run ${row.run} loaded into the draft (${text})`);
  }, [ctx, status]);
  const names = useMemo(() => status?.parameters.map((p) => p.name) ?? [], [status?.parameters]);

  return (
    <div className="sweep-workspace" data-testid="sweep-workspace">
      <section className="sweep-form">
        <h3>Sweep <small>many headless runs of the draft on Ray, apart from the live session</small></h3>
        {params.map((row, i) => (
          <ParamEditor key={i} row={row} index={i} infos={infos} onChange={(r) => setParams(params.map((p, j) => (j === i ? r : p)))} onRemove={() => setParams(params.filter((_, j) => j !== i))} />
        ))}
        <button onClick={() => setParams([...params, blankParam(undefined)])} data-testid="sweep-add-param">+ parameter</button>
        <div className="sweep-settings">
          <label>duration [s]<input value={duration} onChange={(e) => setDuration(e.target.value)} size={5} data-testid="sweep-duration" /></label>
          {random && <><label>samples<input value={samples} onChange={(e) => setSamples(e.target.value)} size={5} data-testid="sweep-samples" /></label>
            <label>seed<input value={seed} onChange={(e) => setSeed(e.target.value)} size={5} data-testid="sweep-seed" /></label></>}
          <label className="wide">objective<input value={objective} onChange={(e) => setObjective(e.target.value)} placeholder="default: worst rms_error of the top-priority CCs + penalties" data-testid="sweep-objective" /></label>
          <span data-testid="sweep-planned">{planned} runs</span>
          <button onClick={start} disabled={running} className="attention" data-testid="sweep-start">▶ Start sweep</button>
          <button onClick={cancel} disabled={!running} data-testid="sweep-cancel">■ Cancel</button>
        </div>
        {problem && <div className="banner error" data-testid="sweep-problem">{problem}</div>}
        {notice && <div className="notice" data-testid="sweep-notice">{notice}</div>}
      </section>
      {status && (
        <section className="sweep-results">
          <div className="sweep-progress" data-testid="sweep-progress" data-state={status.state}>
            <progress max={status.planned} value={status.done} />
            <span>{status.state === "starting" ? "starting Ray…" : `${status.done}/${status.planned} runs, ${status.failed} failed`} ({status.state})</span>
            {status.best && <button onClick={() => load(status.best as SweepRow)} data-testid="sweep-load-best">load best (run {status.best.run}, {Number((status.best.objective ?? 0).toPrecision(4))})</button>}
            {status.error && <span className="error">{status.error}</span>}
          </div>
          <div className="sweep-charts">
            {names.map((n) => <ObjectivePlot key={n} rows={status.rows} name={n} best={status.best} />)}
            {names.length === 2 && <HeatMap rows={status.rows} names={[names[0], names[1]]} />}
          </div>
          <ResultsTable status={status} onLoad={load} />
        </section>
      )}
    </div>
  );
}
