// Forms for entry / exit / do actions (and transition actions), built from the engine's
// action vocabulary (GET /api/skills/catalogue): pick the action, then one field per
// parameter of its type (event, task, number, numbers, trajectory). Never free code.
import { useEffect, useState } from "react";
import type { Json } from "../api";
import type { ActionInfo, ActionParameter, SkillAction, SkillCatalogue } from "./types";

/** A text input that keeps what is typed and commits it on Enter or when it loses focus. */
export function CommitInput({ value, commit, testid, placeholder, list, className }: {
  value: string; commit: (text: string) => void; testid?: string; placeholder?: string; list?: string; className?: string;
}) {
  const [text, setText] = useState(value);
  useEffect(() => setText(value), [value]);
  return (
    <input type="text" value={text} placeholder={placeholder} list={list} className={className} data-testid={testid}
      onChange={(e) => setText(e.target.value)}
      onBlur={() => { if (text !== value) commit(text); }}
      onKeyDown={(e) => { if (e.key === "Enter") { (e.target as HTMLInputElement).blur(); } }} />
  );
}

function parseNumbers(text: string): number[] | null {
  const parts = text.split(/[,\s]+/).filter(Boolean);
  const values = parts.map(Number);
  return parts.length && values.every((v) => Number.isFinite(v)) ? values : null;
}

function numbersText(value: Json | undefined): string {
  if (Array.isArray(value)) return value.join(", ");
  return value === undefined || value === null ? "" : String(value);
}

/** One trajectory key: numbers, a vector "0, 0", points "[[0, 0], [1, 0]]" or a word. */
function parseTrajectoryValue(text: string): Json | undefined {
  const t = text.trim();
  if (!t) return undefined;
  if (t.startsWith("[")) { try { return JSON.parse(t) as Json; } catch { return t; } }
  const numbers = parseNumbers(t);
  if (numbers) return numbers.length === 1 && !t.includes(",") ? numbers[0] : numbers;
  return t;
}

function trajectoryText(value: Json | undefined): string {
  if (value === undefined || value === null) return "";
  if (Array.isArray(value)) return value.some(Array.isArray) ? JSON.stringify(value) : value.join(", ");
  return String(value);
}

function TrajectoryField({ value, change, catalogue, testid }: { value: Json | undefined; change: (v: Json | undefined) => void; catalogue: SkillCatalogue; testid: string }) {
  const spec = (value && typeof value === "object" && !Array.isArray(value) ? value : null) as { [k: string]: Json } | null;
  const type = spec ? String(spec.type ?? "") : "";
  const keys = type && catalogue.trajectories[type] ? catalogue.trajectories[type] : null;
  return (
    <div className="skill-trajectory">
      <select value={spec ? type : ""} data-testid={`${testid}-type`} onChange={(e) => change(e.target.value ? { type: e.target.value } : undefined)}>
        <option value="">(the project's trajectory)</option>
        {Object.keys(catalogue.trajectories).map((t) => <option key={t}>{t}</option>)}
      </select>
      {spec && keys && [...keys.required, ...keys.optional].map((key) => (
        <label key={key} className="skill-param">
          <span>{key}{keys.required.includes(key) ? " *" : ""}</span>
          <CommitInput value={trajectoryText(spec[key])} testid={`${testid}-${key}`} placeholder={keys.required.includes(key) ? "required" : "optional"}
            commit={(text) => { const next = { ...spec }; const v = parseTrajectoryValue(text); if (v === undefined) delete next[key]; else next[key] = v; change(next); }} />
        </label>
      ))}
    </div>
  );
}

function ParameterField({ p, action, update, catalogue, defaultTask, testid }: {
  p: ActionParameter; action: SkillAction; update: (a: SkillAction) => void; catalogue: SkillCatalogue;
  defaultTask: string | null; testid: string;
}) {
  const value = action.args[p.name];
  const set = (v: Json | undefined) => {
    const args = { ...action.args };
    if (v === undefined || v === "") delete args[p.name]; else args[p.name] = v;
    update({ ...action, args });
  };
  let control;
  if (p.type === "event") {
    control = <CommitInput value={typeof value === "string" ? value : ""} commit={(t) => set(t.trim() || undefined)} list="skill-known-events" testid={`${testid}-${p.name}`} placeholder="event name (pick or type)" />;
  } else if (p.type === "task") {
    control = (
      <select value={typeof value === "string" ? value : ""} onChange={(e) => set(e.target.value || undefined)} data-testid={`${testid}-${p.name}`}>
        <option value="">{defaultTask ? `(this file's task: ${defaultTask})` : "(choose a task)"}</option>
        {Object.keys(catalogue.tasks).map((t) => <option key={t}>{t}</option>)}
      </select>
    );
  } else if (p.type === "number") {
    control = <CommitInput className="num" value={value === undefined || value === null ? "" : String(value)} placeholder={p.default !== null ? String(p.default) : ""} testid={`${testid}-${p.name}`}
      commit={(t) => { const n = Number(t); set(t.trim() === "" ? undefined : Number.isFinite(n) ? n : t); }} />;
  } else if (p.type === "numbers") {
    control = <CommitInput value={numbersText(value)} placeholder="one value, or one per output" testid={`${testid}-${p.name}`}
      commit={(t) => { const n = parseNumbers(t); set(t.trim() === "" ? undefined : n ?? t); }} />;
  } else if (p.type === "trajectory") {
    control = <TrajectoryField value={value} change={set} catalogue={catalogue} testid={`${testid}-${p.name}`} />;
  } else {
    control = <CommitInput value={value === undefined ? "" : String(value)} commit={(t) => set(t || undefined)} testid={`${testid}-${p.name}`} />;
  }
  return (
    <label className="skill-param"><span title={p.type}>{p.name}{p.required ? " *" : ""}</span>{control}</label>
  );
}

export function ActionsEditor({ title, actions, change, catalogue, defaultTask, testid }: {
  title: string; actions: SkillAction[]; change: (a: SkillAction[]) => void; catalogue: SkillCatalogue;
  defaultTask: string | null; testid: string;
}) {
  const info = (name: string): ActionInfo | undefined => catalogue.actions.find((a) => a.name === name);
  const first = catalogue.actions[0]?.name ?? "send";
  return (
    <div className="skill-actions" data-testid={testid}>
      <div className="skill-actions-head">{title}
        <button className="small" onClick={() => change([...actions, { action: first, args: {} }])} data-testid={`${testid}-add`} title="Add an action">+ action</button>
      </div>
      {actions.length === 0 && <div className="muted">none</div>}
      {actions.map((a, i) => {
        const entry = info(a.action);
        const update = (next: SkillAction) => change(actions.map((x, j) => (j === i ? next : x)));
        return (
          <div key={i} className="skill-action" data-testid={`${testid}-${i}`}>
            <div className="skill-action-row">
              <select value={a.action} onChange={(e) => update({ action: e.target.value, args: {} })} data-testid={`${testid}-${i}-kind`} title={entry?.doc}>
                {catalogue.actions.map((x) => <option key={x.name}>{x.name}</option>)}
                {!entry && <option>{a.action}</option>}
              </select>
              <button className="small" disabled={i === 0} onClick={() => { const n = actions.slice(); [n[i - 1], n[i]] = [n[i], n[i - 1]]; change(n); }} title="Move up">↑</button>
              <button className="small danger" onClick={() => change(actions.filter((_, j) => j !== i))} title="Remove the action" data-testid={`${testid}-${i}-remove`}>✕</button>
            </div>
            {entry && <div className="hint">{entry.doc}</div>}
            {entry?.parameters.map((p) => <ParameterField key={p.name} p={p} action={a} update={update} catalogue={catalogue} defaultTask={defaultTask} testid={`${testid}-${i}`} />)}
          </div>
        );
      })}
    </div>
  );
}
