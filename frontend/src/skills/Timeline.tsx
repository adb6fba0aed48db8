// The state timeline strip: for each machine (application, iTaSC with its composite task,
// each task FSM), a thin bar of its innermost active state over time, from the live
// frames' `fsm` lists. One history per live client, kept from the first mount on.
import { useEffect, useReducer } from "react";
import type { LiveClient } from "../live";

export interface Segment { state: string; t0: number; t1: number }
const LIFECYCLE = new Set(["Idle", "Configuring", "Configured", "Starting", "Started", "Running", "Stopping", "Stopped", "Emergency"]);
const KEEP_S = 120;

/** Per machine, the segments of its innermost active state (oldest first). */
export class StateHistory {
  rows: Record<string, Segment[]> = {};
  private lastT = -1;
  constructor(private live: LiveClient) { live.subscribe(() => this.take()); this.take(); }

  take(): void {
    const frame = this.live.frame;
    if (!frame) return;
    if (frame.t < this.lastT - 1e-9) this.rows = {}; // a reset: time went back
    this.lastT = frame.t;
    const innermost: Record<string, string> = {};
    for (const entry of frame.fsm) {
      const at = entry.indexOf(":");
      const machine = entry.slice(0, at), state = entry.slice(at + 1);
      // the iTaSC level's Running holds the composite task: show its state instead
      if (!(machine in innermost) || !LIFECYCLE.has(state) || LIFECYCLE.has(innermost[machine])) innermost[machine] = state;
    }
    for (const [machine, state] of Object.entries(innermost)) {
      const row = (this.rows[machine] ??= []);
      const last = row[row.length - 1];
      if (last && last.state === state) last.t1 = frame.t;
      else { if (last) last.t1 = frame.t; row.push({ state, t0: frame.t, t1: frame.t }); }
      while (row.length > 1 && row[0].t1 < frame.t - KEEP_S) row.shift();
    }
  }
}

const histories = new WeakMap<LiveClient, StateHistory>();
export function historyOf(live: LiveClient): StateHistory {
  let h = histories.get(live);
  if (!h) { h = new StateHistory(live); histories.set(live, h); }
  return h;
}

/** A stable colour per state name. */
export function stateColour(name: string): string {
  if (name === "Emergency") return "#d93025";
  if (LIFECYCLE.has(name)) return "#9aa5b5";
  let h = 0;
  for (const c of name) h = (h * 31 + c.charCodeAt(0)) % 360;
  return `hsl(${h}, 55%, 58%)`;
}

export function SkillTimeline({ live, compact = false }: { live: LiveClient; compact?: boolean }) {
  const history = historyOf(live);
  const [, redraw] = useReducer((x: number) => x + 1, 0);
  useEffect(() => live.subscribe(redraw), [live]);
  // compact (beside the plots): the iTaSC level only, i.e. the composite task's states
  const machines = Object.keys(history.rows).filter((m) => !compact || m === "itasc");
  if (!machines.length) return compact ? null : <div className="muted" data-testid="skill-timeline">No FSM states yet: start the run.</div>;
  const t1 = live.frame?.t ?? 0;
  const t0 = Math.max(0, Math.min(...machines.map((m) => history.rows[m][0]?.t0 ?? t1)), t1 - (compact ? 30 : KEEP_S));
  const span = Math.max(t1 - t0, 1e-6);
  return (
    <div className={`skill-timeline${compact ? " compact" : ""}`} data-testid={compact ? "skill-timeline-strip" : "skill-timeline"}>
      {machines.map((m) => (
        <div key={m} className="skill-timeline-row">
          <span className="skill-timeline-name" title={m}>{m === "itasc" ? (compact ? "composite task" : "iTaSC") : m}</span>
          <div className="skill-timeline-bar">
            {history.rows[m].filter((s) => s.t1 >= t0).map((s, i) => {
              const left = ((Math.max(s.t0, t0) - t0) / span) * 100;
              const width = Math.max(((s.t1 - Math.max(s.t0, t0)) / span) * 100, 0.4);
              return <span key={i} className="skill-timeline-seg" data-state={s.state} style={{ left: `${left}%`, width: `${width}%`, background: stateColour(s.state) }} title={`${s.state}: ${s.t0.toFixed(2)}–${s.t1.toFixed(2)} s`}>{width > 8 ? s.state : ""}</span>;
            })}
          </div>
        </div>
      ))}
      <div className="skill-timeline-axis muted"><span>{t0.toFixed(1)} s</span><span>{t1.toFixed(1)} s</span></div>
    </div>
  );
}
