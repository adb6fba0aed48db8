// Live plots (uPlot): y against yd and the error per task, joint velocities against their
// limits. Pause, zoom (drag; double-click resets), pick signals (click the legend),
// export CSV and PNG. The plotted data is on window.__studio.plots for the browser tests.
import { useEffect, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { LiveClient, Series } from "./live";

const COLORS = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324", "#469990", "#808000"];

export interface PlotSpec { id: string; title: string; unit: string; series: { label: string; col: string; dash?: boolean; color?: string }[]; source: () => Series | undefined; constants?: { label: string; value: number }[] }

declare global { interface Window { __studio?: { plots: Record<string, { t: number[]; cols: Record<string, (number | null)[]> }>; [k: string]: unknown } } }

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

export function Plot({ spec, paused }: { spec: PlotSpec; paused: boolean }) {
  const box = useRef<HTMLDivElement>(null);
  const plot = useRef<uPlot | null>(null);
  const key = spec.series.map((s) => s.col).join("|") + (spec.constants ?? []).map((c) => c.value).join("|");
  useEffect(() => {
    const el = box.current!;
    const series: uPlot.Series[] = [{ label: "t [s]" }];
    spec.series.forEach((s, i) => series.push({ label: s.label, stroke: s.color ?? COLORS[i % COLORS.length], width: 1.5, dash: s.dash ? [6, 4] : undefined, spanGaps: false }));
    (spec.constants ?? []).forEach((c) => series.push({ label: c.label, stroke: "#999", width: 1, dash: [2, 3] }));
    const opts: uPlot.Options = {
      width: Math.max(200, el.clientWidth), height: Math.max(120, el.clientHeight - 30),
      series, legend: { show: true, live: false },
      scales: {
        x: { time: false },
        // a flat signal (an error at 1e-15) still gets a readable axis
        y: { range: (_u, min, max) => (max - min > 1e-6 ? uPlot.rangeNum(min, max, 0.1, true) : [min - 1e-3, max + 1e-3]) as uPlot.Range.MinMax },
      },
      axes: [{ label: "t [s]", size: 30, labelSize: 14 }, { label: spec.unit, size: 55, labelSize: 14, values: (_u, splits) => splits.map(tickLabel) }],
      cursor: { drag: { x: true, y: false } },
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
      const cols = spec.series.map((s) => (src?.cols[s.col] ?? []).slice(0, t.length));
      const consts = (spec.constants ?? []).map((c) => t.map(() => c.value));
      const zoomed = u.scales.x.min !== undefined && u.select.width > 0;
      u.setData([t, ...cols, ...consts] as uPlot.AlignedData, !zoomed);
      window.__studio ??= { plots: {} };
      const record: Record<string, (number | null)[]> = {};
      spec.series.forEach((s, i) => { record[s.label] = cols[i]; });
      window.__studio.plots[spec.id] = { t, cols: record };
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
      <div className="plot-body" ref={box} data-plot={spec.id} />
    </div>
  );
}

export function taskPlots(live: LiveClient, task: string, outputs: string[]): PlotSpec[] {
  return [
    {
      id: `y-${task}`, title: `${task}: y (solid) and yd (dashed)`, unit: "m / rad",
      series: outputs.flatMap((o, i) => [{ label: `y ${o}`, col: `y${i}`, color: COLORS[i % COLORS.length] }, { label: `yd ${o}`, col: `yd${i}`, dash: true, color: COLORS[i % COLORS.length] }]),
      source: () => live.tasks[task],
    },
    {
      id: `e-${task}`, title: `${task}: error yd − y`, unit: "m / rad",
      series: [{ label: "‖e‖", col: "norm", color: "#000" }, ...outputs.map((o, i) => ({ label: `e ${o}`, col: `e${i}`, color: COLORS[i % COLORS.length] }))],
      source: () => live.tasks[task],
    },
  ];
}

export function usePaused(): [boolean, (p: boolean) => void] { return useState(false); }
