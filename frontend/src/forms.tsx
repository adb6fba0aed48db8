// Forms built from the project's JSON Schema (GET /api/project/schema): one field per
// property, with units, bounds and the validation message next to the field.
import type { Json } from "./api";
import { Term } from "./glossary";
import { JointTable, jointRows, parseJointRows, type JointRow } from "./JointTable";
import { SearchSelect } from "./SearchSelect";

export type SchemaNode = { [k: string]: unknown };
export type FormValues = Record<string, string | boolean | string[] | JointRow[]>;

export interface FieldDef {
  key: string; label: string; help?: string; unit?: string; required?: boolean;
  kind: "text" | "number" | "integer" | "bool" | "select" | "search" | "multi" | "vector" | "numlist" | "range" | "joints";
  min?: number; max?: number; exclusiveMin?: number; length?: number; options?: string[];
  /** a glossary entry explaining the field (<Term>) */
  term?: string;
  /** where the value goes in the item (default: the key split at dots; output names have dots) */
  path?: string[];
}

/** Where a field's value lives in the item. */
export function fieldPath(field: FieldDef): string[] { return field.path ?? field.key.split("."); }

/** Units and bounds the schema does not carry (validated by the engine). */
const UNITS: Record<string, string> = {
  kp: "1/s", "offset.xyz": "m", "offset.rpy": "rad", "base.xyz": "m", "base.rpy": "rad",
  speed: "m/s or rad/s", radius: "m", side: "m", frequency: "Hz", rate_hz: "Hz",
  max_velocity: "per s", max_acceleration: "per s²", q: "rad",
  max_error: "unit of the output", ramp_time: "s", "tip.xyz": "m", "tip.rpy": "rad",
};
const EXTRA_MIN: Record<string, number> = { kp: 0, weights: 0, max_error: 0 };
/** Fields whose label is an iTaSC term (the glossary explains it on hover). */
const TERMS: Record<string, string> = { vkc: "vkc", priority: "priority", o1: "object frame", o2: "object frame", outputs: "feature coordinates", "trajectory.type": "trajectory generator", chain: "vkc" };
const EXTRA_EXCLUSIVE_MIN: Record<string, number> = { speed: 0, radius: 0, side: 0, frequency: 0, max_velocity: 0, max_acceleration: 0 };

function resolve(schema: SchemaNode, node: SchemaNode): SchemaNode {
  const ref = node.$ref as string | undefined;
  if (ref) return (schema.$defs as Record<string, SchemaNode>)[ref.split("/").pop() as string];
  return node;
}

/** Fields of a `$defs` model; `overrides` change or add fields, `skip` drops some. */
export function fieldsFromSchema(schema: SchemaNode | null, def: string, overrides: Record<string, Partial<FieldDef>> = {}, skip: string[] = []): FieldDef[] {
  if (!schema) return [];
  const model = (schema.$defs as Record<string, SchemaNode>)[def];
  const required = new Set((model.required as string[]) ?? []);
  const out: FieldDef[] = [];
  for (const [key, raw] of Object.entries(model.properties as Record<string, SchemaNode>)) {
    if (skip.includes(key)) continue;
    let node = resolve(schema, raw);
    const variants = ((node.anyOf as SchemaNode[]) ?? [node]).map((n) => resolve(schema, n)).filter((n) => n.type !== "null");
    const types = variants.map((v) => v.type as string);
    node = variants[0] ?? node;
    const base: FieldDef = {
      key, label: (raw.title as string) ?? key, help: (raw.description as string) ?? undefined,
      required: required.has(key), unit: UNITS[key], kind: "text", term: TERMS[key],
      min: (node.minimum as number | undefined) ?? EXTRA_MIN[key],
      max: node.maximum as number | undefined,
      exclusiveMin: (node.exclusiveMinimum as number | undefined) ?? EXTRA_EXCLUSIVE_MIN[key],
    };
    if (node.title === "Pose" || (node.properties && (node.properties as SchemaNode).xyz)) {
      for (const part of ["xyz", "rpy"]) {
        out.push({ ...base, key: `${key}.${part}`, label: `${base.label} ${part}`, kind: "vector", length: 3, unit: UNITS[`${key}.${part}`], required: false, help: part === "rpy" ? "roll, pitch, yaw (URDF: R = Rz·Ry·Rx)" : "x, y, z" });
      }
      continue;
    }
    if (types.includes("number") && types.includes("array")) base.kind = "numlist";
    else if (types[0] === "number") base.kind = "number";
    else if (types[0] === "integer") base.kind = "integer";
    else if (types[0] === "boolean") base.kind = "bool";
    else if (types[0] === "array" && (node.items as SchemaNode | undefined)?.type === "number") { base.kind = "vector"; base.length = node.minItems === node.maxItems ? (node.minItems as number | undefined) : undefined; }
    else if (types[0] === "array") base.kind = "multi";
    else if (types[0] === "object") continue; // free-form: custom widgets (trajectory) or hidden
    out.push({ ...base, ...(overrides[key] ?? {}) });
  }
  for (const [key, extra] of Object.entries(overrides)) {
    // overrides of skipped keys stay out (a ready VKC chain has no joint table)
    if (!skip.includes(key) && !out.some((f) => f.key === key) && extra.kind) out.push({ key, label: key, ...extra } as FieldDef);
  }
  return out;
}

function numberList(text: string): number[] | null {
  const parts = text.split(/[\s,;]+/).filter((p) => p.length);
  const values = parts.map(Number);
  return parts.length && values.every((v) => Number.isFinite(v)) ? values : null;
}

function bounds(field: FieldDef, v: number): string | null {
  if (field.min !== undefined && v < field.min) return `must be ≥ ${field.min}`;
  if (field.max !== undefined && v > field.max) return `must be ≤ ${field.max}`;
  if (field.exclusiveMin !== undefined && v <= field.exclusiveMin) return `must be > ${field.exclusiveMin}`;
  return null;
}

/** Check one field; returns the parsed value or an error message. */
export function parseField(field: FieldDef, raw: FormValues[string] | undefined): { value?: Json; error?: string } {
  if (field.kind === "bool") return { value: Boolean(raw) };
  if (field.kind === "joints") return parseJointRows((raw as JointRow[] | undefined) ?? []);
  if (field.kind === "range") {
    const [low, high] = ((raw as string[] | undefined) ?? ["", ""]).map((t) => (t ?? "").trim());
    if (!low && !high) return { value: null };
    const parse = (t: string) => (t ? Number(t) : null);
    const lo = parse(low), hi = parse(high);
    if ((lo !== null && !Number.isFinite(lo)) || (hi !== null && !Number.isFinite(hi))) return { error: "ymin and ymax must be numbers (empty: open side)" };
    if (lo !== null && hi !== null && lo > hi) return { error: `ymin ${lo} > ymax ${hi}` };
    return { value: [lo, hi] };
  }
  if (field.kind === "multi") {
    const list = (raw as string[] | undefined) ?? [];
    if (field.required && !list.length) return { error: "pick at least one" };
    return { value: list.length ? list : null };
  }
  const text = ((raw as string | undefined) ?? "").trim();
  if (!text) return field.required ? { error: "required" } : { value: null };
  switch (field.kind) {
    case "number": case "integer": {
      const v = Number(text);
      if (!Number.isFinite(v)) return { error: "not a number" };
      if (field.kind === "integer" && !Number.isInteger(v)) return { error: "must be a whole number" };
      const b = bounds(field, v);
      return b ? { error: b } : { value: v };
    }
    case "vector": case "numlist": {
      const values = numberList(text);
      if (!values) return { error: "numbers separated by commas" };
      if (field.length && values.length !== field.length) return { error: `needs ${field.length} numbers` };
      for (const v of values) { const b = bounds(field, v); if (b) return { error: b }; }
      return { value: field.kind === "numlist" && values.length === 1 ? values[0] : values };
    }
    default: return { value: text };
  }
}

/** Parse a whole form into a nested object (keys with dots nest). */
export function parseForm(fields: FieldDef[], values: FormValues): { value: Record<string, Json>; errors: Record<string, string> } {
  const value: Record<string, Json> = {};
  const errors: Record<string, string> = {};
  for (const field of fields) {
    const r = parseField(field, values[field.key]);
    if (r.error) { errors[field.key] = r.error; continue; }
    if (r.value === null || r.value === undefined) continue;
    const parts = fieldPath(field);
    let target = value;
    for (const p of parts.slice(0, -1)) target = (target[p] ??= {}) as Record<string, Json>;
    target[parts[parts.length - 1]] = r.value;
  }
  return { value, errors };
}

/** Form values (strings) of an existing item. */
export function formValues(fields: FieldDef[], item: Record<string, unknown>): FormValues {
  const out: FormValues = {};
  for (const field of fields) {
    let v: unknown = item;
    for (const p of fieldPath(field)) v = v && typeof v === "object" ? (v as Record<string, unknown>)[p] : undefined;
    if (field.kind === "bool") out[field.key] = Boolean(v);
    else if (field.kind === "joints") out[field.key] = jointRows(v);
    else if (field.kind === "range") out[field.key] = Array.isArray(v) ? [0, 1].map((i) => (v[i] === null || v[i] === undefined ? "" : String(v[i]))) : ["", ""];
    else if (field.kind === "multi") out[field.key] = Array.isArray(v) ? (v as string[]) : [];
    else if (Array.isArray(v)) out[field.key] = (v as number[]).join(", ");
    else out[field.key] = v === undefined || v === null ? "" : String(v);
  }
  return out;
}

export function Form(props: { fields: FieldDef[]; values: FormValues; errors: Record<string, string>; onChange: (key: string, value: FormValues[string]) => void; idPrefix: string }) {
  const { fields, values, errors, onChange, idPrefix } = props;
  return (
    <div className="form">
      {fields.map((f) => {
        const id = `${idPrefix}-${f.key.replace(/\./g, "-")}`;
        const error = errors[f.key];
        const hint = [f.unit ? `[${f.unit}]` : "", f.min !== undefined ? `≥ ${f.min}` : "", f.exclusiveMin !== undefined ? `> ${f.exclusiveMin}` : "", f.max !== undefined ? `≤ ${f.max}` : ""].filter(Boolean).join(" ");
        let input;
        if (f.kind === "bool") {
          input = <input id={id} type="checkbox" checked={Boolean(values[f.key])} onChange={(e) => onChange(f.key, e.target.checked)} />;
        } else if (f.kind === "select") {
          input = (
            <select id={id} value={(values[f.key] as string) ?? ""} onChange={(e) => onChange(f.key, e.target.value)}>
              <option value="">{f.required ? "— choose —" : "— none —"}</option>
              {(f.options ?? []).map((o) => <option key={o} value={o}>{o}</option>)}
            </select>
          );
        } else if (f.kind === "search") {
          input = <SearchSelect id={id} value={(values[f.key] as string) ?? ""} options={f.options ?? []} invalid={Boolean(error)} onChange={(v) => onChange(f.key, v)} />;
        } else if (f.kind === "joints") {
          input = <JointTable id={id} rows={(values[f.key] as JointRow[] | undefined) ?? []} error={error} onChange={(rows) => onChange(f.key, rows)} />;
        } else if (f.kind === "range") {
          const [low, high] = (values[f.key] as string[] | undefined) ?? ["", ""];
          input = (
            <div className="row range" id={id}>
              <input id={`${id}-min`} className="num" type="text" inputMode="decimal" placeholder="ymin (open)" value={low ?? ""} aria-invalid={Boolean(error)} onChange={(e) => onChange(f.key, [e.target.value, high ?? ""])} />
              <span className="muted">≤ y ≤</span>
              <input id={`${id}-max`} className="num" type="text" inputMode="decimal" placeholder="ymax (open)" value={high ?? ""} aria-invalid={Boolean(error)} onChange={(e) => onChange(f.key, [low ?? "", e.target.value])} />
            </div>
          );
        } else if (f.kind === "multi") {
          const chosen = (values[f.key] as string[]) ?? [];
          input = (
            <div className="multi" id={id}>
              {(f.options ?? []).length === 0 && <span className="muted">nothing to choose yet</span>}
              {(f.options ?? []).map((o) => (
                <label key={o} className="chip">
                  <input type="checkbox" data-option={o} checked={chosen.includes(o)} onChange={(e) => onChange(f.key, e.target.checked ? [...chosen, o] : chosen.filter((c) => c !== o))} />
                  {o}
                </label>
              ))}
            </div>
          );
        } else {
          input = <input id={id} type="text" inputMode={f.kind === "text" ? "text" : "decimal"} value={(values[f.key] as string) ?? ""}
            placeholder={f.kind === "vector" ? Array(f.length).fill("0").join(", ") : f.kind === "numlist" ? "one value, or one per output" : ""}
            aria-invalid={Boolean(error)} onChange={(e) => onChange(f.key, e.target.value)} />;
        }
        return (
          <div className={`field ${error ? "invalid" : ""} ${f.kind === "joints" ? "wide" : ""}`} key={f.key}>
            <label htmlFor={id} title={f.help}>{(f.term ?? TERMS[f.key]) ? <Term term={(f.term ?? TERMS[f.key]) as string}>{f.label}</Term> : f.label}{f.required ? " *" : ""}</label>
            <div className="control">
              {input}
              {hint && <span className="hint">{hint}</span>}
              {error && <div className="error" role="alert" data-field={f.key}>{error}</div>}
              {f.help && !error && <div className="help">{f.help}</div>}
            </div>
          </div>
        );
      })}
    </div>
  );
}
