// Live plots (uPlot): y against yd and the error per task, joint velocities against their
// limits. One y axis per unit (metres left, radians right: a 30 cm line is not flattened by
// an angle near π); angles shown unwrapped (yd continuous, y within ±π of yd, as the engine
// reads the error), no line across a gap in the data (a null row, see live.ts). Pause, zoom
// (drag; double-click resets), pick signals (click the legend), export CSV and PNG. The
// plotted (displayed) data is on window.__studio.plots for the browser tests.
import { useEffect, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { useReplayTime } from "./store";
import type { LiveClient, Series } from "./live";

const COLORS = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324", "#469990", "#808000"];

export interface PlotSeries {
  label: string; col: string; dash?: boolean; color?: string;
  /** the series' unit (its y axis); default: the plot's */
  unit?: string;
  /** an angle [rad]: "unwrap" shows it continuous; a column name shows it within ±π of that
   * column's displayed values (y beside its unwrapped yd) */
  angle?: "unwrap" | string;
}
export interface PlotSpec { id: string; title: string; unit: string; series: PlotSeries[]; source: () => Series | undefined; constants?: { label: string; value: number; unit?: string }[] }

const TWO_PI = 2 * Math.PI;
/** an angle difference brought into [−π, π) */
export function wrapAngle(a: number): number { return a - TWO_PI * Math.floor((a + Math.PI) / TWO_PI); }

/** `values` continuous: each sample moved by a multiple of 2π to within π of the one before
 * (nulls are gaps; the sample after a gap continues from the last one seen). */
export function unwrap(values: (number | null)[]): (number | null)[] {
  let prev: number | null = null;
  return values.map((v) => {
    if (v === null || !Number.isFinite(v)) return v;
    prev = prev === null ? v : prev + wrapAngle(v - prev);
    return prev;
  });
}

/** `values` moved by multiples of 2π to within π of `ref` sample by sample. */
export function near(values: (number | null)[], ref: (number | null)[]): (number | null)[] {
  return values.map((v, i) => {
    const r = ref[i];
    if (v === null || r === null || r === undefined) return v;
    return r - wrapAngle(r - v);
  });
}

/** The columns as displayed: angles unwrapped / placed beside their reference. */
export function displayColumns(series: PlotSeries[], raw: (number | null)[][]): (number | null)[][] {
  const byCol: Record<string, (number | null)[]> = {};
  const out = raw.map((col, i) => { const s = series[i]; const v = s.angle === "unwrap" ? unwrap(col) : col; byCol[s.col] = v; return v; });
  return out.map((col, i) => { const a = series[i].angle; return a && a !== "unwrap" && byCol[a] ? near(col, byCol[a]) : col; });
}

/** The units of a plot's axes, in order (the plot's own first). */
export function plotUnits(spec: PlotSpec): string[] {
  const units = [spec.unit];
  for (const s of spec.series) if (s.unit && !units.includes(s.unit)) units.push(s.unit);
  return units;
}

declare global { interface Window { __studio?: { plots: Record<string, { t: number[]; cols: Record<string, (number | null)[]>; units?: Record<string, string> }>; [k: string]: unknown } } }

function exportCsv(spec: PlotSpec, data: uPlot.AlignedData): void {
  const header = ["t", ...spec.series.map((s) => s.label)].join(",");
  const rows = (data[0] as number[]).map((t, i) => [t, ...spec.series.map((_, k) => data[k + 1][i] ?? "")].join(","));
  download(`${spec.id}.csv`, "data:text/csv;charset=utf-8," + encodeURIComponent([header, ...rows].join("\n")));
}
function download(name: string, href: string): void {
  const a = document.createElement("a"); a.href = href; a.download = name; a.click();
}

function tickLabel(v: number): string {
  const a = Math.abs(v);
  if (a < 1e-12) return "0";
  if (a < 0.01 || a >= 1e4) return v.toExponential(1);
  return String(+v.toPrecision(3));
}

/** The replay's time as a vertical line across the plot (nothing when live or off the axis). */
function drawReplayCursor(u: uPlot, t: number | null): void {
  if (t === null) return;
  const x = u.valToPos(t, "x", true);
  const { left, top, width, height } = u.bbox;
  if (!Number.isFinite(x) || x < left || x > left + width) return;
  const ctx = u.ctx;
  ctx.save();
  ctx.strokeStyle = "#d9480f"; ctx.lineWidth = 2 * uPlot.pxRatio; ctx.setLineDash([]);
  ctx.beginPath(); ctx.moveTo(x, top); ctx.lineTo(x, top + height); ctx.stroke();
  ctx.restore();
}

export function Plot({ spec, paused }: { spec: PlotSpec; paused: boolean }) {
  const box = useRef<HTMLDivElement>(null);
  const plot = useRef<uPlot | null>(null);
  // a replay's time: a cursor line in the plot (store.ts's replayTime)
  const replay = useReplayTime();
  const replayAt = useRef(replay);
  useEffect(() => { replayAt.current = replay; plot.current?.redraw(false, false); }, [replay]);
  const key = spec.series.map((s) => `${s.col}:${s.unit ?? ""}`).join("|") + (spec.constants ?? []).map((c) => c.value).join("|");
  useEffect(() => {
    const el = box.current!;
    const units = plotUnits(spec);
    const series: uPlot.Series[] = [{ label: "t [s]" }];
    spec.series.forEach((s, i) => series.push({ label: units.length > 1 && !s.label.includes("[") ? `${s.label} [${s.unit ?? spec.unit}]` : s.label, scale: s.unit ?? spec.unit, stroke: s.color ?? COLORS[i % COLORS.length], width: 1.5, dash: s.dash ? [6, 4] : undefined, spanGaps: false }));
    (spec.constants ?? []).forEach((c) => series.push({ label: c.label, scale: c.unit ?? spec.unit, stroke: "#999", width: 1, dash: [2, 3] }));
    // a flat signal (an error at 1e-15) still gets a readable axis
    const range: uPlot.Scale.Range = (_u, min, max) => (max - min > 1e-6 ? uPlot.rangeNum(min, max, 0.1, true) : [min - 1e-3, max + 1e-3]) as uPlot.Range.MinMax;
    const scales: uPlot.Scales = { x: { time: false } };
    for (const unit of units) scales[unit] = { range };
    const axes: uPlot.Axis[] = [{ label: "t [s]", size: 30, labelSize: 14 }];
    units.forEach((unit, i) => axes.push({ scale: unit, label: unit, side: i === 0 ? 3 : 1, grid: { show: i === 0 }, size: 55, labelSize: 14, values: (_u, splits) => splits.map(tickLabel) }));
    const opts: uPlot.Options = {
      width: Math.max(200, el.clientWidth), height: Math.max(120, el.clientHeight - 30),
      series, legend: { show: true, live: false }, scales, axes,
      cursor: { drag: { x: true, y: false } },
      hooks: { draw: [(u) => drawReplayCursor(u, replayAt.current)] },
    };
    const empty: uPlot.AlignedData = [[], ...series.slice(1).map(() => [])];
    const u = new uPlot(opts, empty, el);
    plot.current = u;
    const ro = new ResizeObserver(() => u.setSize({ width: Math.max(200, el.clientWidth), height: Math.max(120, el.clientHeight - 30) }));
    ro.observe(el);
    return () => { ro.disconnect(); u.destroy(); plot.current = null; };
  }, [spec.id, key]); // eslint-disable-line react-hooks/exhaustive-deps

  const current = useRef(spec);
  current.current = spec;
  useEffect(() => {
    if (paused) return;
    const timer = window.setInterval(() => {
      const spec = current.current;
      const u = plot.current; const src = spec.source();
      if (!u) return;
      const t = src ? src.t.slice() : [];
      const cols = displayColumns(spec.series, spec.series.map((s) => (src?.cols[s.col] ?? []).slice(0, t.length)));
      const consts = (spec.constants ?? []).map((c) => t.map(() => c.value));
      const zoomed = u.scales.x.min !== undefined && u.select.width > 0;
      u.setData([t, ...cols, ...consts] as uPlot.AlignedData, !zoomed);
      window.__studio ??= { plots: {} };
      const record: Record<string, (number | null)[]> = {};
      const units: Record<string, string> = {};
      spec.series.forEach((s, i) => { record[s.label] = cols[i]; units[s.label] = s.unit ?? spec.unit; });
      window.__studio.plots[spec.id] = { t, cols: record, units };
    }, 150);
    return () => window.clearInterval(timer);
  }, [paused, spec.id, key]); // eslint-disable-line react-hooks/exhaustive-deps

  return (
    <div className="plot">
      <div className="plot-head">
        <b>{spec.title}</b>
        <span className="spacer" />
        <button className="small" title="Export the plotted data as CSV" onClick={() => plot.current && exportCsv(spec, plot.current.data)}>CSV</button>
        <button className="small" title="Export the plot as PNG" onClick={() => { const c = box.current?.querySelector("canvas"); if (c) download(`${spec.id}.png`, c.toDataURL("image/png")); }}>PNG</button>
      </div>
      <div className="plot-body" ref={box} data-plot={spec.id} data-replay-t={replay ?? undefined} />
    </div>
  );
}

/** The plots of a CC: y (solid) against yd (dashed), and the error yd − y, each output on the
 * axis of its unit (`units`: one per output, "m" or "rad"; joints' own). The error norm is
 * taken per unit (‖e‖ when all outputs share one). */
export function taskPlots(live: LiveClient, task: string, outputs: string[], units: string[] = []): PlotSpec[] {
  const unitOf = (i: number) => units[i] ?? "m / rad";
  const kinds = [...new Set(outputs.map((_, i) => unitOf(i)))];
  const first = kinds[0] ?? "m / rad";
  const angle = (i: number, ref?: string) => (unitOf(i) === "rad" ? (ref ?? "unwrap") : undefined);
  const norms = kinds.length > 1 ? kinds.map((u) => ({ label: `‖e‖ [${u}]`, col: `norm:${u}`, color: "#000", unit: u, dash: u !== first })) : [{ label: "‖e‖", col: "norm", color: "#000", unit: first }];
  return [
    {
      id: `y-${task}`, title: `${task}: y (solid) and yd (dashed)`, unit: first,
      series: outputs.flatMap((o, i) => [
        { label: `y ${o}`, col: `y${i}`, color: COLORS[i % COLORS.length], unit: unitOf(i), angle: angle(i, `yd${i}`) },
        { label: `yd ${o}`, col: `yd${i}`, dash: true, color: COLORS[i % COLORS.length], unit: unitOf(i), angle: angle(i) },
      ]),
      source: () => live.tasks[task],
    },
    {
      id: `e-${task}`, title: `${task}: error yd − y`, unit: first,
      series: [...norms, ...outputs.map((o, i) => ({ label: `e ${o}`, col: `e${i}`, color: COLORS[i % COLORS.length], unit: unitOf(i) }))],
      source: () => live.tasks[task],
    },
  ];
}

export function usePaused(): [boolean, (p: boolean) => void] { return useState(false); }
