// Dialogs that add an element to the draft: forms from the JSON Schema, choices from the
// running session (bodies, segments, features, joints) and the catalog.
import { useMemo, useState } from "react";
import type { Json, ProjectSpec } from "./api";
import { clone } from "./draft";
import { fieldsFromSchema, Form, parseForm, type FieldDef, type FormValues } from "./forms";
import type { StudioContext } from "./App";
import type { Selection } from "./Inspector";
import { RobotPicker } from "./RobotPicker";

export type AddKind = "robot" | "object" | "frame" | "vkc" | "cc";

const LISTS = { robot: "robots", object: "objects", frame: "object_frames", vkc: "virtual_kinematic_chains", cc: "constraint_controllers" } as const;
const DEFS = { robot: "RobotSpec", object: "ObjectSpec", frame: "ObjectFrameSpec", vkc: "VKCSpec", cc: "CCSpec" } as const;
const TITLES = { robot: "Add a robot", object: "Add an object", frame: "Add an object frame", vkc: "Add a virtual kinematic chain", cc: "Add a constraint-controller" } as const;

const KIND_WORDS = { robot: "robot", object: "object", frame: "object frame", vkc: "VKC", cc: "CC" } as const;

/** Why `to` cannot be the new name of the `kind` element now called `from` (another element
 * of its list has it), or null. Bodies (robots and objects) share one list of names. */
export function nameInUse(spec: ProjectSpec, kind: AddKind, from: string, to: string): string | null {
  if (!to || to === from) return null;
  const lists: (keyof typeof LISTS)[] = kind === "robot" || kind === "object" ? ["robot", "object"] : [kind];
  for (const k of lists) {
    if ((spec[LISTS[k]] as { name: string }[]).some((x) => x.name === to)) return `the name ${to} is taken by another ${KIND_WORDS[k]}: pick another (or rename that one first)`;
  }
  return null;
}

/** Feature coordinates of a VKC: from the live stream, or the ready chain's names. */
const CHAIN_FEATURES: Record<string, string[]> = {
  cartesian: ["x", "y", "z", "rx", "ry", "rz"], cylindrical: ["theta", "r", "z", "rx", "ry", "rz"],
  spherical: ["polar", "azimuth", "distance", "rx", "ry", "rz"],
};

export function featuresOf(ctx: StudioContext, vkc: string): string[] {
  const fromRun = ctx.live.hello?.vkcs[vkc];
  if (fromRun) return fromRun;
  const spec = ctx.draft.virtual_kinematic_chains.find((v) => v.name === vkc);
  if (Array.isArray(spec?.joints)) return (spec.joints as { name: string }[]).map((j) => j.name);
  return CHAIN_FEATURES[spec?.chain ?? "cartesian"] ?? [];
}

/** Parameters of the ready objects (studio.scene.objects), all lengths [m] > 0. */
export const OBJECT_PARAMETERS: Record<string, Record<string, number>> = {
  table: { size: 2, height: 1, thickness: 1 }, barrel: { radius: 1, height: 1 }, sphere: { radius: 1 }, box: { size: 3 },
};
/** The chain of a VKC that lists its own joints (studio.project.schema.CUSTOM_CHAIN). */
export const CUSTOM_CHAIN = "custom";
/** Parameters of the ready VKC chains that take some (studio.tasks.library). */
export const CHAIN_PARAMETERS: Record<string, string[]> = { laser_on_cylinder: ["radius"] };
const POSITIVE = ["speed", "frequency", "max_velocity", "max_acceleration", "radius", "side"];

/** The fields of a trajectory generator under `prefix` (trajectory, motion): its type, then
 * the parameters of the chosen type from the catalog. */
export function trajectoryFields(prefix: string, label: string, ctx: StudioContext, values: FormValues, vectorHelp: string, vectorLength?: number, typeHelp?: string): FieldDef[] {
  const ttype = values[`${prefix}.type`] as string;
  const fields: FieldDef[] = [{ key: `${prefix}.type`, label, kind: "select", options: Object.keys(ctx.catalog?.trajectories ?? {}), help: typeHelp, term: "trajectory generator" }];
  for (const [param, type] of Object.entries(ctx.catalog?.trajectories[ttype] ?? {})) {
    if (type === "repeat") fields.push({ key: `${prefix}.${param}`, label: `  ${param}`, kind: "select", options: ["once", "back_and_forth"] });
    else fields.push({ key: `${prefix}.${param}`, label: `  ${param}`, kind: type === "vector" ? "vector" : "number", length: type === "vector" ? vectorLength : undefined, required: true, help: type === "vector" ? vectorHelp : undefined, exclusiveMin: POSITIVE.includes(param) ? 0 : undefined });
  }
  return fields;
}

/** The unit of a CC output: joints [rad or m], lengths of the ready chains [m], angles [rad]. */
function outputUnit(output: string): string {
  if (output.includes(".")) return "rad or m";
  return ["x", "y", "z", "r", "distance", "d"].includes(output) ? "m" : "rad";
}

export function buildFields(kind: AddKind, ctx: StudioContext, values: FormValues): FieldDef[] {
  const { draft, schema, bodies, catalog } = ctx;
  const bodyNames = [...draft.robots.map((r) => r.name), ...draft.objects.map((o) => o.name)];
  const frames = draft.object_frames.map((f) => f.name);
  switch (kind) {
    case "robot": return fieldsFromSchema(schema, DEFS.robot, { model: { kind: "text", help: "pick a model above (example-robot-data), or a URDF path in the project (an uploaded robot: robots/NAME/…)" }, q: { kind: "numlist", unit: "rad" } }, ["joint_weights", "locked_joints"]); // Wq: the inspector's joint table (JointWeights.tsx)
    case "object": {
      const fields = fieldsFromSchema(schema, DEFS.object, { model: { kind: "select", options: catalog?.object_models ?? [], help: "primitive shape; empty parameters: its default size" } }, ["motion", "uncertainty"]);
      const model = values.model as string;
      for (const [param, length] of Object.entries(OBJECT_PARAMETERS[model] ?? {})) {
        fields.push({ key: `parameters.${param}`, label: `shape ${param}`, kind: length > 1 ? "vector" : "number", length: length > 1 ? length : undefined, unit: "m", exclusiveMin: 0, help: length > 1 ? `${length} lengths (${["x", "y", "z"].slice(0, length).join(", ")}); empty: the default` : "empty: the default" });
      }
      fields.push(...trajectoryFields("motion", "Motion", ctx, values, "x, y, z [m] (world axes)", 3, "a known motion of the base position (added to base xyz over time); none: it stands still"));
      return fields;
    }
    case "frame": {
      const body = values.body as string;
      const segments = body ? ctx.segmentsOf(body) : undefined;
      const current = values.segment as string | undefined;
      const options = segments && current && !segments.includes(current) ? [current, ...segments] : segments; // a frame of the file stays choosable
      return fieldsFromSchema(schema, DEFS.frame, {
        body: { kind: "select", options: bodyNames },
        segment: { kind: "search", options: options ?? [], help: !body ? "pick the body first" : segments ? `a link of ${body} (type to search)` : `reading the links of ${body}…` },
      });
    }
    case "vkc": {
      const custom = values.chain === CUSTOM_CHAIN;
      const fields = fieldsFromSchema(schema, DEFS.vkc, {
        o1: { kind: "select", options: frames, help: "the frame the chain starts at" }, o2: { kind: "select", options: frames, help: "the frame the chain ends at" },
        chain: { kind: "select", options: [...(catalog?.chains ?? []), CUSTOM_CHAIN], help: custom ? "custom: your own joint list below" : "a ready chain, or custom: your own joint list; its joints are the feature coordinates χf" },
        joints: { kind: "joints", label: "joints (o1 → o2)", help: "1-DOF virtual joints in order from o1 to o2; each joint's value is a feature coordinate χf (translation [m], rotation [rad]); the offset moves the joint's frame from the previous one's" },
      }, custom ? ["initial"] : ["initial", "joints", "tip"]).map((f) => (f.key.startsWith("tip.") ? { ...f, label: `o2 offset ${f.key.slice(4)}`, help: `${f.key.endsWith("rpy") ? "roll, pitch, yaw" : "x, y, z"} of o2 in the last joint's frame (empty: none)` } : f));
      if (custom) return fields;
      for (const param of CHAIN_PARAMETERS[values.chain as string] ?? []) fields.push({ key: `parameters.${param}`, label: `  ${param}`, kind: "number", unit: "m", exclusiveMin: 0, help: "empty: the chain's default" });
      return fields;
    }
    case "cc": {
      const vkc = values.vkc as string;
      const joints = Object.values(bodies).flatMap((b) => b.joints);
      const fields = fieldsFromSchema(schema, DEFS.cc, {
        vkc: { kind: "select", options: draft.virtual_kinematic_chains.map((v) => v.name), help: "the VKC whose feature coordinates it constrains (none: joints only)" },
        outputs: { kind: "multi", options: [...(vkc ? featuresOf(ctx, vkc) : []), ...joints], required: true, help: "feature coordinates of the VKC and/or joints" },
        max_error: { help: "limits the error the controller acts on, |yd − y| ≤ max_error (one value, or one per output; empty: no limit)" },
      }, ["o1", "o2", "ranges"]);
      for (const output of (values.outputs as string[] | undefined) ?? []) {
        fields.push({ key: `ranges.${output}`, path: ["ranges", output], label: `  range of ${output}`, kind: "range", unit: outputUnit(output), help: "a range output ymin ≤ y ≤ ymax instead of tracking yd; leave one side empty for a one-sided range, both for an equality" });
      }
      fields.push(...trajectoryFields("trajectory", "Trajectory", ctx, values, "one value per output", undefined, "none: hold the outputs where they start"));
      return fields;
    }
  }
}

/** Map the validator's messages ("constraint_controllers.3.kp: …") to form fields. */
export function mapErrors(messages: string[], list: string, index: number, fields: FieldDef[]): { fieldErrors: Record<string, string>; other: string[] } {
  const fieldErrors: Record<string, string> = {}; const other: string[] = [];
  for (const m of messages) {
    const match = m.match(new RegExp(`${list}\\.${index}\\.([A-Za-z_]+)(?:\\.([A-Za-z_]+))?[^:]*:\\s*(.*)`));
    let key = match && (fields.find((f) => f.key === `${match[1]}.${match[2]}`)?.key ?? fields.find((f) => f.key === match[1] || f.key.startsWith(`${match[1]}.`))?.key);
    if (match && match[1] === "trajectory") { // "trajectory 'line': 'start' must be …": the parameter's field
      for (const quoted of match[3].matchAll(/'([A-Za-z_]+)'/g)) {
        const f = fields.find((x) => x.key === `trajectory.${quoted[1]}`);
        if (f) key = f.key;
      }
    }
    let text = match ? match[3].replace(/^trajectory:\s*/, "") : m.replace(/^.*?project\.yaml:\s*/, "");
    const joint = m.match(new RegExp(`${list}\\.${index}\\.joints\\.(\\d+)\\.`));
    if (match && joint && !text.startsWith("joint ")) text = `joint ${Number(joint[1]) + 1}: ${text}`; // the row of the joint table
    if (match && key) fieldErrors[key] = text;
    else other.push(text);
  }
  return { fieldErrors, other };
}

export function AddDialog({ kind, ctx, close, select }: { kind: AddKind; ctx: StudioContext; close: () => void; select: (s: Selection) => void }) {
  const [values, setValues] = useState<FormValues>(() => (kind === "cc" ? { priority: "2", kp: "1.0", weights: "1.0", active: true } : kind === "frame" ? { "offset.xyz": "0, 0, 0", "offset.rpy": "0, 0, 0" } : kind === "vkc" ? { chain: "cartesian" } : {}) as FormValues);
  const [errors, setErrors] = useState<Record<string, string>>({});
  const [other, setOther] = useState<string[]>([]);
  const [checking, setChecking] = useState(false);
  const fields = useMemo(() => buildFields(kind, ctx, values), [kind, ctx, values]);
  const list = LISTS[kind];

  const change = (key: string, value: FormValues[string]) => {
    setValues((v) => ({ ...v, [key]: value }));
    setErrors((e) => { const n = { ...e }; delete n[key]; return n; });
  };

  const submit = async () => {
    const { value, errors: found } = parseForm(fields, values);
    const taken = value.name ? nameInUse(ctx.draft, kind, "", value.name as string) : null;
    if (taken) found.name = taken;
    setErrors(found); setOther([]);
    if (Object.keys(found).length) return;
    for (const generator of ["trajectory", "motion"]) if (value[generator] && !(value[generator] as Record<string, Json>).type) delete value[generator];
    const next: ProjectSpec = clone(ctx.draft);
    (next[list] as unknown[]).push(value);
    setChecking(true);
    try {
      const messages = await ctx.validate(next);
      const index = (next[list] as unknown[]).length - 1;
      const mapped = mapErrors(messages, list, index, fields);
      if (messages.length) { setErrors(mapped.fieldErrors); setOther(mapped.other); return; }
      ctx.edit(() => next, `added ${kind} ${value.name}`);
      select({ kind, name: value.name as string });
      close();
    } catch (e) { setOther([String(e)]); } finally { setChecking(false); }
  };

  return (
    <div className="modal-bg" onKeyDown={(e) => { if (e.key === "Escape") close(); }}>
      <div className="modal" data-testid={`add-${kind}-dialog`}>
        <h3>{TITLES[kind]}</h3>
        <p className="muted">Added to the draft; <b>Configure</b> or <b>Start</b> puts it in the running session, <b>Save</b> in the file.</p>
        {kind === "robot" && <RobotPicker value={values.model as string | undefined} onPick={(model) => change("model", model)} />}
        <Form fields={fields} values={values} errors={errors} onChange={change} idPrefix={`add-${kind}`} />
        {other.length > 0 && <div className="error block" role="alert">{other.map((m) => <div key={m}>{m}</div>)}</div>}
        <div className="buttons">
          <button onClick={close}>Cancel</button>
          <button className="primary" onClick={submit} disabled={checking} data-testid="add-submit">{checking ? "checking…" : "Add"}</button>
        </div>
      </div>
    </div>
  );
}
