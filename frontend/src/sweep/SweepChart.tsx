// The sweep's charts: the objective against each parameter (uPlot, one dot per run, the
// best ringed) and, for two parameters, a heat map of the objective over both (canvas).
import { useEffect, useRef } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Json } from "../api";
import type { SweepRow } from "./types";

function axisValues(rows: SweepRow[], name: string): { xs: number[]; labels: string[] | null } {
  const raw = rows.map((r) => r.params[name]);
  if (raw.every((v) => typeof v === "number")) return { xs: raw as number[], labels: null };
  const labels = [...new Set(raw.map((v) => String(v)))].sort();
  return { xs: raw.map((v) => labels.indexOf(String(v))), labels };
}

export function ObjectivePlot({ rows, name, best }: { rows: SweepRow[]; name: string; best: SweepRow | null }) {
  const holder = useRef<HTMLDivElement>(null);
  const good = rows.filter((r) => r.objective !== null && !r.error);
  useEffect(() => {
    const el = holder.current;
    if (!el) return;
    const { xs, labels } = axisValues(good, name);
    const points = xs.map((x, i) => [x, good[i].objective as number, good[i].run === best?.run ? (good[i].objective as number) : null] as const)
      .sort((a, b) => a[0] - b[0]);
    const data: uPlot.AlignedData = [points.map((p) => p[0]), points.map((p) => p[1]), points.map((p) => p[2])];
    const opts: uPlot.Options = {
      width: 380, height: 240, title: `objective vs ${name}`,
      scales: { x: { time: false }, y: { auto: true } },
      axes: [{ label: name, values: labels ? (_u, ticks) => ticks.map((t) => labels[Math.round(t)] ?? "") : undefined }, { label: "objective", size: 80, values: (_u, ticks) => ticks.map((t) => (t === 0 ? "0" : t.toExponential(1))) }],
      series: [{ label: name }, { label: "objective", stroke: "#2a6fdb", paths: () => null, points: { show: true, size: 7, fill: "#2a6fdb" } },
        { label: "best", stroke: "#d62728", paths: () => null, points: { show: true, size: 13, width: 2, fill: "transparent" } }],
      legend: { show: false },
    };
    const plot = new uPlot(opts, data, el);
    return () => plot.destroy();
  }, [good.length, name, best?.run]); // eslint-disable-line react-hooks/exhaustive-deps
  return <div className="sweep-plot" ref={holder} data-testid={`sweep-plot-${name}`} data-points={good.length} />;
}

function colour(t: number): string {
  const hue = 240 - 240 * Math.min(1, Math.max(0, t)); // blue (low objective) to red
  return `hsl(${hue}, 70%, 50%)`;
}

/** Objective over two parameters: a cell per pair of values (the mean where repeated). */
export function HeatMap({ rows, names }: { rows: SweepRow[]; names: [string, string] }) {
  const canvas = useRef<HTMLCanvasElement>(null);
  const good = rows.filter((r) => r.objective !== null && !r.error);
  const key = (v: Json) => String(v);
  const xs = [...new Set(good.map((r) => key(r.params[names[0]])))].sort((a, b) => Number(a) - Number(b) || a.localeCompare(b));
  const ys = [...new Set(good.map((r) => key(r.params[names[1]])))].sort((a, b) => Number(a) - Number(b) || a.localeCompare(b));
  useEffect(() => {
    const ctx = canvas.current?.getContext("2d");
    if (!ctx || !canvas.current) return;
    const { width, height } = canvas.current;
    ctx.clearRect(0, 0, width, height);
    const cells = new Map<string, number[]>();
    for (const r of good) {
      const k = `${key(r.params[names[0]])}|${key(r.params[names[1]])}`;
      cells.set(k, [...(cells.get(k) ?? []), r.objective as number]);
    }
    const values = [...cells.values()].map((v) => v.reduce((a, b) => a + b, 0) / v.length);
    const lo = Math.min(...values), hi = Math.max(...values);
    const left = 60, bottom = 30, w = (width - left) / Math.max(1, xs.length), h = (height - bottom) / Math.max(1, ys.length);
    ctx.font = "10px sans-serif";
    xs.forEach((x, i) => ys.forEach((y, j) => {
      const v = cells.get(`${x}|${y}`);
      if (!v) return;
      const mean = v.reduce((a, b) => a + b, 0) / v.length;
      ctx.fillStyle = colour(hi > lo ? (mean - lo) / (hi - lo) : 0);
      ctx.fillRect(left + i * w, (ys.length - 1 - j) * h, w - 1, h - 1);
    }));
    ctx.fillStyle = "#333";
    xs.forEach((x, i) => ctx.fillText(Number(x).toPrecision(3).replace(/\.?0+$/, "") || x, left + i * w + 2, height - 16));
    ys.forEach((y, j) => ctx.fillText(Number(y).toPrecision(3).replace(/\.?0+$/, "") || y, 2, (ys.length - 1 - j) * h + h / 2));
    ctx.fillText(names[0], left, height - 3);
  }, [good.length, names[0], names[1]]); // eslint-disable-line react-hooks/exhaustive-deps
  return (
    <figure className="sweep-heat" data-testid="sweep-heatmap">
      <canvas ref={canvas} width={360} height={240} />
      <figcaption>objective over {names[0]} (x) and {names[1]} (y): blue low, red high</figcaption>
    </figure>
  );
}
