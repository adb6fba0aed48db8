// The replay timeline: every run is recorded in the back end (/api/replay); the slider
// scrubs the recording back and forth — the 3D view shows the recorded robot, the plot
// its cursor at the same instant, the panel the active FSM states, the events taken and
// every CC's y and yd. Live goes back to the running session. A recording exports as a
// file, is saved in the project's recordings/ folder and re-opened from there; breakpoints
// on FSM states and events pause the run when they are entered or taken.
import { useCallback, useEffect, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { api, tokenQuery } from "../api";
import { replayTime } from "../store";
import "./replay.css";

interface Summary {
  frames: number; cap: number; period_s: number; t_start: number | null; t_end: number | null;
  imported: boolean; project: string; replaying: boolean; cursor: number | null;
  breakpoints: { states: string[]; events: string[] }; last_hit: { kind: string; name: string; t: number } | null;
}
interface TaskSample { name: string; outputs: string[]; y: number[]; yd: number[]; active: boolean }
interface Sample { t: number; steps: number; state: string; fsm: string[]; tasks: TaskSample[]; events: { name: string; t: number }[] }
interface SeriesData { task: string; outputs: string[]; t: number[]; y: number[][]; yd: number[][] }

const fmt = (v: number) => (Math.abs(v) < 1e-12 ? "0" : Math.abs(v) < 0.001 ? v.toExponential(2) : v.toFixed(4));
const COLORS = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4"];

/** Sends the newest cursor, one request in flight at a time (a drag makes many). */
function useLatestCursor(onSample: (s: Sample | null) => void) {
  const pending = useRef<number | null>(null);
  const busy = useRef(false);
  const send = useCallback(async (t: number) => {
    pending.current = t;
    if (busy.current) return;
    busy.current = true;
    while (pending.current !== null) {
      const value = pending.current;
      pending.current = null;
      try { onSample(await api<Sample>("PUT", "/api/replay/cursor", { t: value })); } catch { onSample(null); }
    }
    busy.current = false;
  }, [onSample]);
  return send;
}

function ReplayPlot({ series, t }: { series: SeriesData | null; t: number | null }) {
  const box = useRef<HTMLDivElement>(null);
  const plot = useRef<uPlot | null>(null);
  useEffect(() => {
    plot.current?.destroy();
    plot.current = null;
    if (!box.current || !series || !series.t.length) return;
    const cols: uPlot.Series[] = [{ label: "t [s]" }];
    const data: (number | null)[][] = [series.t];
    series.outputs.forEach((name, i) => {
      cols.push({ label: name, stroke: COLORS[i % COLORS.length], width: 1.5 });
      cols.push({ label: `${name}d`, stroke: COLORS[i % COLORS.length], width: 1, dash: [6, 4] });
      data.push(series.y.map((row) => row[i]), series.yd.map((row) => row[i]));
    });
    plot.current = new uPlot({ width: Math.max(300, box.current.clientWidth), height: 150, series: cols, scales: { x: { time: false } }, legend: { show: true }, cursor: { drag: { x: false, y: false } } }, data as uPlot.AlignedData, box.current);
    return () => { plot.current?.destroy(); plot.current = null; };
  }, [series]);
  useEffect(() => {
    const u = plot.current;
    if (!u || t === null || !series) return;
    const index = series.t.findIndex((x) => x >= t - 1e-9);
    if (index < 0) return;
    u.setCursor({ left: u.valToPos(series.t[index], "x"), top: 10 });
    // what the plot's cursor shows, for the browser tests
    (window as unknown as { __replayCursor?: unknown }).__replayCursor = { task: series.task, t: series.t[index], y: series.y[index], yd: series.yd[index], idx: u.cursor.idx };
  }, [t, series]);
  return <div ref={box} className="replay-plot" data-testid="replay-plot" />;
}

export function ReplayPanel() {
  const [summary, setSummary] = useState<Summary | null>(null);
  const [sample, setSample] = useState<Sample | null>(null);
  const [task, setTask] = useState("");
  const [series, setSeries] = useState<SeriesData | null>(null);
  const [name, setName] = useState("recording");
  const [points, setPoints] = useState("");
  const [message, setMessage] = useState("");
  const send = useLatestCursor(setSample);

  const refresh = useCallback(() => { api<Summary>("GET", "/api/replay").then(setSummary).catch(() => undefined); }, []);
  useEffect(() => { refresh(); const timer = window.setInterval(refresh, 1000); return () => window.clearInterval(timer); }, [refresh]);
  const replaying = summary?.replaying ?? false;
  // the live plots draw the replay's time as their cursor (store.ts)
  useEffect(() => { if (sample) replayTime.set(sample.t); }, [sample]);
  useEffect(() => { if (summary && !summary.replaying) replayTime.set(null); }, [summary]);
  const tasks = sample?.tasks.map((x) => x.name) ?? [];
  const shownTask = task && tasks.includes(task) ? task : tasks[0] ?? "";
  useEffect(() => {
    if (!shownTask || !replaying) return;
    api<SeriesData>("GET", `/api/replay/series?task=${encodeURIComponent(shownTask)}`).then(setSeries).catch(() => setSeries(null));
  }, [shownTask, replaying, summary?.t_end, summary?.imported]);

  const scrub = (t: number) => { send(t); };
  const live = async () => { await api("DELETE", "/api/replay/cursor"); setSample(null); replayTime.set(null); refresh(); };
  const act = async (what: string, call: () => Promise<unknown>) => {
    try { await call(); setMessage(what); } catch (e) { setMessage(`${what} failed: ${(e as Error).message}`); }
    refresh();
  };
  const setBreakpoints = () => {
    const names = points.split(",").map((p) => p.trim()).filter(Boolean);
    const states = names.filter((n) => !n.startsWith("e_")), events = names.filter((n) => n.startsWith("e_"));
    act(`breakpoints: ${names.join(", ") || "none"}`, () => api("PUT", "/api/replay/breakpoints", { states, events }));
  };
  const t0 = summary?.t_start ?? 0, t1 = summary?.t_end ?? 0;
  const cursor = sample?.t ?? summary?.cursor ?? t1;
  const shown = sample?.tasks.find((x) => x.name === shownTask);
  return (
    <div className="replay" data-testid="replay-panel">
      <div className="replay-bar">
        <button className={`small ${replaying ? "" : "active"}`} onClick={live} data-testid="replay-live" title="Show the running session">● Live</button>
        <input type="range" min={t0} max={t1} step={summary?.period_s ?? 0.04} value={Math.min(Math.max(cursor, t0), t1)} disabled={!summary?.frames}
          onChange={(e) => scrub(Number(e.target.value))} data-testid="replay-slider" aria-label="replay time" />
        <input type="number" className="replay-t" step={0.04} value={Number(cursor.toFixed(2))} onChange={(e) => { const v = Number(e.target.value); if (Number.isFinite(v)) scrub(v); }} data-testid="replay-time" title="Go to this time [s]" />
        <span className="muted" data-testid="replay-extent">{summary?.frames ? `${t0.toFixed(2)}–${t1.toFixed(2)} s, ${summary.frames}/${summary.cap} frames${summary.imported ? ` (opened: ${summary.project})` : ""}` : "nothing recorded yet: start a run"}</span>
      </div>
      {replaying && sample && (
        <div className="replay-now" data-testid="replay-now">
          <span data-testid="replay-cursor">t = {sample.t.toFixed(3)} s</span> <span className="muted">({sample.state}, tick {sample.steps})</span>
          <div className="replay-states" data-testid="replay-states">{sample.fsm.map((s) => <span key={s} className="chip">{s}</span>)}</div>
          <div className="muted">events: {sample.events.slice(-5).map((e) => `${e.name} @ ${e.t.toFixed(2)} s`).join(", ") || "—"}</div>
        </div>
      )}
      {replaying && (
        <div className="replay-values">
          <label className="inline">task <select value={shownTask} onChange={(e) => setTask(e.target.value)} data-testid="replay-task">{tasks.map((x) => <option key={x}>{x}</option>)}</select></label>
          {shown && <span data-testid="replay-values">{shown.outputs.map((o, i) => `${o}: y ${fmt(shown.y[i])}, yd ${fmt(shown.yd[i])}`).join("; ")}</span>}
          <ReplayPlot series={series} t={sample?.t ?? null} />
        </div>
      )}
      <div className="replay-files">
        <a href={`/api/replay/export${tokenQuery ? "?" + tokenQuery : ""}`} download data-testid="replay-export">Export…</a>
        <input value={name} onChange={(e) => setName(e.target.value)} aria-label="recording name" data-testid="replay-name" />
        <button className="small" onClick={() => act(`saved recordings/${name}.json.gz`, () => api("POST", "/api/replay/save", { name }))} data-testid="replay-save">Save</button>
        <button className="small" onClick={() => act(`opened ${name}`, () => api("POST", "/api/replay/open", { name }))} data-testid="replay-open">Open</button>
        {summary?.imported && <button className="small" onClick={() => act("back to the live recording", () => api("DELETE", "/api/replay/import"))}>Close opened</button>}
        <label className="inline" title="FSM states (fsm:State or State) and events (e_…) that pause the run, comma separated">breakpoints <input value={points} onChange={(e) => setPoints(e.target.value)} placeholder="TraceFigureOnTableAndBarrel, e_next" data-testid="replay-breakpoints" /></label>
        <button className="small" onClick={setBreakpoints} data-testid="replay-set-breakpoints">Set</button>
        {summary?.last_hit && <span className="warn" data-testid="replay-hit">paused at {summary.last_hit.kind} {summary.last_hit.name} (t = {summary.last_hit.t.toFixed(2)} s)</span>}
        <span className="muted">{message}</span>
      </div>
    </div>
  );
}
