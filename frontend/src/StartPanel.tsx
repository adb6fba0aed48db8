// The start panel: what the inspector shows while nothing is selected (so, on first open):
// the example projects with one line each, the guided tutorials, "new from a template" and
// the three steps of the studio. The toolbar's "Start here" brings it back.
import { useEffect, useState } from "react";
import { api, type ProjectEntry } from "./api";
import type { StudioContext } from "./App";
import { Term } from "./glossary";
import { startTutorial, TUTORIALS } from "./teaching/tutorials";

/** The first sentence of a description (one line in the list). */
export function firstSentence(text: string): string {
  const m = text.match(/^(.*?\.)(\s|$)/);
  return (m ? m[1] : text).trim();
}

export function StartPanel({ ctx }: { ctx: StudioContext }) {
  const [projects, setProjects] = useState<ProjectEntry[] | null>(null);
  useEffect(() => { api<ProjectEntry[]>("GET", "/api/studio/projects").then(setProjects).catch(() => setProjects([])); }, []);
  return (
    <div className="start-panel" data-testid="start-panel">
      <h3>Start here</h3>
      <p className="muted">Select an element in the scene tree to edit it. Build a task in three steps: <b>+</b> an <Term term="object frame">object frame</Term> on each body, <b>+ VKC</b> between two frames, <b>+ CC</b> on its <Term term="feature coordinates">coordinates</Term>; then <b>▶ Start</b>.</p>
      <h4>Guided tutorials</h4>
      <ul className="start-list">
        {TUTORIALS.map((t) => (
          <li key={t.id}><b>{t.title}</b> <span className="muted">({t.project})</span>
            <button className="small primary" onClick={() => startTutorial(t.id, ctx.live)} data-testid={`start-tutorial-${t.id}`}>Start</button>
          </li>
        ))}
      </ul>
      <h4>Example projects</h4>
      <ul className="start-list" data-testid="start-examples">
        {projects === null && <li className="muted">loading…</li>}
        {projects?.map((p) => (
          <li key={p.name} data-example={p.name} title={p.description}><b>{p.name}</b>{p.open ? <span className="mark">open now</span> : <button className="small" onClick={() => ctx.openProject("open", p.name)} data-testid={`start-open-${p.name}`}>Open</button>}
            <div className="muted one-line">{p.description ? firstSentence(p.description) : "—"}</div>
          </li>
        ))}
      </ul>
      <div className="buttons"><button className="small" onClick={() => ctx.openProject("new")} data-testid="start-new">New project from a template…</button></div>
    </div>
  );
}
