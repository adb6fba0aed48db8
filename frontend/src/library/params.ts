// The parameters of a package (params/schema.json) as fields of forms.tsx: the package's
// JSON Schema is wrapped as a `$defs` model, its `type: [number, array]` written as the
// `anyOf` forms.tsx reads, and its `x-unit` shown as the field's unit.
import type { Json } from "../api";
import { fieldsFromSchema, parseField, type FieldDef, type FormValues, type SchemaNode } from "../forms";
import type { PackageInfo, ParameterSchema } from "./types";

function asSchemaNode(p: ParameterSchema): SchemaNode {
  const types = Array.isArray(p.type) ? p.type : [p.type];
  const variants = types.map((t) => (t === "array" ? { type: "array", items: p.items ?? { type: "number" } } : { type: t, minimum: p.minimum, maximum: p.maximum }));
  return { description: p.description, ...(variants.length > 1 ? { anyOf: variants } : variants[0]) };
}

/** One field per parameter, with its unit, bounds and description. */
export function parameterFields(info: PackageInfo): FieldDef[] {
  const properties = info.parameters.properties ?? {};
  const model: SchemaNode = { properties: Object.fromEntries(Object.entries(properties).map(([k, p]) => [k, asSchemaNode(p)])), required: [] };
  const overrides: Record<string, Partial<FieldDef>> = {};
  for (const [key, p] of Object.entries(properties)) overrides[key] = { unit: p["x-unit"] || undefined, min: p.minimum, max: p.maximum };
  return fieldsFromSchema({ $defs: { Parameters: model } }, "Parameters", overrides);
}

function asText(value: Json | undefined): string | boolean {
  if (typeof value === "boolean") return value;
  if (Array.isArray(value)) return value.join(", ");
  return value === undefined || value === null ? "" : String(value);
}

/** The form values of the package's defaults. */
export function defaultValues(info: PackageInfo, fields: FieldDef[]): FormValues {
  const out: FormValues = {};
  for (const f of fields) out[f.key] = asText(info.defaults[f.key] ?? info.parameters.properties?.[f.key]?.default);
  return out;
}

/** The parameters that differ from the defaults, as `set` items (`kp=8`), and the
 *  client-side problems by field. */
export function parameterSettings(info: PackageInfo, fields: FieldDef[], values: FormValues): { set: string[]; errors: Record<string, string> } {
  const set: string[] = [];
  const errors: Record<string, string> = {};
  for (const f of fields) {
    const parsed = parseField(f, values[f.key]);
    if (parsed.error) { errors[f.key] = parsed.error; continue; }
    const fallback = info.defaults[f.key] ?? info.parameters.properties?.[f.key]?.default;
    if (parsed.value === null || parsed.value === undefined) { errors[f.key] = `enter a value (the package's default is ${JSON.stringify(fallback)})`; continue; }
    if (JSON.stringify(parsed.value) !== JSON.stringify(fallback)) set.push(`${f.key}=${JSON.stringify(parsed.value)}`);
  }
  return { set, errors };
}
