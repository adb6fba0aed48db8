// The live stream (WebSocket /api/live): keeps the latest frame and a time series per
// signal in ring buffers for the plots. Reconnects on its own.

export interface TaskFrame { y: number[]; yd: number[]; e: number[]; w: number[]; kp: number[]; active: boolean }
export interface Stats {
  ticks: number; late: number; late_fraction: number; missed_fraction: number;
  worst_lateness_ms: number; skipped: number; tick_mean_us: number; tick_max_us: number;
}
export interface LiveEvent { seq: number; name: string; t: number; tick: number; source: string }
export interface Frame {
  type: "frame"; seq: number; wall: number; state: string;
  error: { message: string; kind: string; tick: number; time: number } | null;
  t: number; steps: number; q: number[]; qdot: number[];
  tasks: Record<string, TaskFrame>; features: Record<string, number[]>;
  fsm: string[]; events: LiveEvent[]; stats: Stats;
}
export interface Hello {
  type: "hello"; project: string; rate_hz: number; joints: string[];
  tasks: Record<string, string[]>; vkcs: Record<string, string[]>; scene_version: number;
  /** per CC: the unit of each output ("m" or "rad"); per joint: "rad" or "m" */
  units?: Record<string, string[]>; joint_units?: string[];
}

export const HISTORY = 1800; // samples kept per signal (60 s at 30 Hz)
/** A step in time longer than this [s] (and than GAP_FACTOR typical steps) is a gap in the
 * data (a task absent for a while, frames not received): a row of nulls marks it, so the
 * plots draw no line across it. */
export const GAP_S = 0.5;
const GAP_FACTOR = 4;

/** One time series: t and named columns, appended together. */
export class Series {
  t: number[] = [];
  cols: Record<string, (number | null)[]> = {};
  /** the typical time step [s] (a running mean of the steps that were no gap) */
  private step = 0;
  push(t: number, values: Record<string, number>): void {
    const last = this.t.length ? this.t[this.t.length - 1] : null;
    if (last !== null && t < last) this.clear(); // reset: time went back
    else if (last !== null) {
      const dt = t - last;
      if (dt > GAP_S && (this.step === 0 || dt > GAP_FACTOR * this.step)) this.pushGap(last + dt / 2);
      else if (dt > 0) this.step = this.step ? 0.9 * this.step + 0.1 * dt : dt;
    }
    this.t.push(t);
    for (const [k, v] of Object.entries(values)) {
      const col = (this.cols[k] ??= new Array<number | null>(this.t.length - 1).fill(null));
      col.push(v);
    }
    for (const col of Object.values(this.cols)) if (col.length < this.t.length) col.push(null);
    if (this.t.length > HISTORY) {
      this.t.splice(0, this.t.length - HISTORY);
      for (const col of Object.values(this.cols)) col.splice(0, col.length - HISTORY);
    }
  }
  /** a row of nulls at time `t`: the plots break their lines there */
  private pushGap(t: number): void {
    this.t.push(t);
    for (const col of Object.values(this.cols)) col.push(null);
  }
  clear(): void { this.t = []; this.cols = {}; this.step = 0; }
}

export class LiveClient {
  hello: Hello | null = null;
  frame: Frame | null = null;
  connected = false;
  /** per task: y_i, yd_i, e_i and |e| */
  tasks: Record<string, Series> = {};
  qdot = new Series();
  events: LiveEvent[] = [];
  private lastEventSeq = -1;
  private aliases: Record<string, string> = {};
  private socket: WebSocket | null = null;
  private listeners = new Set<() => void>();
  private closed = false;
  tickRate = 0;
  private lastTicks: { ticks: number; wall: number } | null = null;

  constructor(private url: string) { this.connect(); }

  subscribe(fn: () => void): () => void { this.listeners.add(fn); return () => { this.listeners.delete(fn); }; }

  close(): void { this.closed = true; this.socket?.close(); }

  private connect(): void {
    const socket = new WebSocket(this.url);
    this.socket = socket;
    socket.onopen = () => { this.connected = true; this.emit(); };
    socket.onclose = () => {
      this.connected = false; this.emit();
      if (!this.closed) window.setTimeout(() => this.connect(), 1000);
    };
    socket.onmessage = (message) => {
      const data = JSON.parse(message.data as string) as Hello | Frame;
      if (data.type === "hello") { this.hello = data; this.emit(); return; }
      this.onFrame(data);
    };
  }

  private onFrame(frame: Frame): void {
    if (this.frame && frame.t < this.frame.t) { // reset
      for (const s of Object.values(this.tasks)) s.clear();
      this.qdot.clear();
    }
    const running = frame.state === "running" || !this.frame || frame.t !== this.frame.t;
    this.frame = frame;
    // before the first tick the tasks' values are not computed yet (zeros): not plotted
    if (running && frame.steps > 0) {
      for (const [name, task] of Object.entries(frame.tasks)) {
        const values: Record<string, number> = {};
        let sq = 0;
        const units = this.hello?.units?.[name] ?? [];
        const perUnit: Record<string, number> = {};
        task.y.forEach((v, i) => { values[`y${i}`] = v; });
        task.yd.forEach((v, i) => { values[`yd${i}`] = v; });
        task.e.forEach((v, i) => { values[`e${i}`] = v; sq += v * v; const u = units[i]; if (u) perUnit[u] = (perUnit[u] ?? 0) + v * v; });
        values.norm = Math.sqrt(sq); // all outputs (one unit: the plots' ‖e‖)
        for (const [u, s2] of Object.entries(perUnit)) values[`norm:${u}`] = Math.sqrt(s2); // per unit
        (this.tasks[this.aliases[name] ?? name] ??= new Series()).push(frame.t, values);
      }
      const qd: Record<string, number> = {};
      frame.qdot.forEach((v, i) => { qd[`j${i}`] = v; });
      this.qdot.push(frame.t, qd);
    }
    for (const e of frame.events) {
      if (e.seq > this.lastEventSeq) { this.events.push(e); this.lastEventSeq = e.seq; }
    }
    if (this.events.length > 500) this.events.splice(0, this.events.length - 500);
    if (this.lastTicks && frame.wall - this.lastTicks.wall >= 1) {
      this.tickRate = (frame.stats.ticks - this.lastTicks.ticks) / (frame.wall - this.lastTicks.wall);
      this.lastTicks = { ticks: frame.stats.ticks, wall: frame.wall };
    } else if (!this.lastTicks || frame.stats.ticks < this.lastTicks.ticks) {
      this.lastTicks = { ticks: frame.stats.ticks, wall: frame.wall };
    }
    this.emit();
  }

  /** A task was renamed in the session: its plotted history goes on under the new name
   * (frames still carrying the old name are counted to the new one). */
  renameTask(from: string, to: string): void {
    const series = this.tasks[from];
    if (series && !this.tasks[to]) this.tasks[to] = series;
    delete this.tasks[from];
    delete this.aliases[to];
    this.aliases[from] = to;
    this.emit();
  }

  private emit(): void { for (const fn of this.listeners) fn(); }
}
