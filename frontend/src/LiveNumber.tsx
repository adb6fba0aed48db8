// A number field that changes the running session: the text typed is only a draft of the
// value until it is complete and valid, and it is sent on Enter or when the field is left —
// never on a keystroke (typing "-5" over "2" must not send 25, clearing must not send 0).
// Escape restores the live value. Bounds come from the project's schema (forms.tsx).
import { useEffect, useRef, useState } from "react";
import { parseField, type FieldDef } from "./forms";

export interface LiveNumberProps {
  id: string; value: number; field: FieldDef; testId?: string;
  /** send a complete, valid value; a rejected promise shows its message at the field */
  send: (value: number) => Promise<unknown>;
}

/** Parse the text of a live number field: a finite number within the field's bounds. */
export function parseLiveNumber(field: FieldDef, text: string): { value?: number; error?: string } {
  const r = parseField({ ...field, kind: "number", required: true }, text);
  if (r.error) return { error: `${field.label}: ${r.error === "required" ? "type a number" : r.error}` };
  return { value: r.value as number };
}

export function LiveNumber({ id, value, field, testId, send }: LiveNumberProps) {
  const [text, setText] = useState(String(value));
  const [error, setError] = useState<string | null>(null);
  const editing = useRef(false);
  // the live value shows while the person is not typing (a slider or another client moved it)
  useEffect(() => { if (!editing.current) setText(String(value)); }, [value]);
  const commit = () => {
    editing.current = false;
    const r = parseLiveNumber(field, text);
    if (r.error !== undefined || r.value === undefined) { setError(r.error ?? "not a number"); return; }
    setError(null);
    if (r.value === value) { setText(String(value)); return; }
    send(r.value).catch((e) => setError(String(e?.message ?? e)));
  };
  const hint = [field.unit ? `[${field.unit}]` : "", field.min !== undefined ? `≥ ${field.min}` : "", field.exclusiveMin !== undefined ? `> ${field.exclusiveMin}` : "", field.max !== undefined ? `≤ ${field.max}` : ""].filter(Boolean).join(" ");
  return (
    <span className={`live-number ${error ? "invalid" : ""}`}>
      <input id={id} className="num" type="text" inputMode="decimal" value={text} data-testid={testId} aria-invalid={Boolean(error)} title={`${hint} — Enter or leave the field to send`}
        onChange={(e) => { editing.current = true; setText(e.target.value); const r = parseLiveNumber(field, e.target.value); setError(r.error ?? null); }}
        onKeyDown={(e) => { if (e.key === "Enter") { e.preventDefault(); commit(); } else if (e.key === "Escape") { editing.current = false; setText(String(value)); setError(null); } }}
        onBlur={() => { if (editing.current) commit(); }} />
      {error ? <span className="error" role="alert" data-testid={testId ? `${testId}-error` : undefined}>{error} (not sent)</span> : editing.current && text !== String(value) ? <span className="hint">Enter to send</span> : null}
    </span>
  );
}
