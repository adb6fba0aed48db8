// The form's parameter rows as `NAME=VALUES` of `itasc-studio sweep --param` (the server
// checks them against the schema again), client-side checks with the schema's bounds, and
// writing a run's values into the draft by path.
import type { Json, ProjectSpec } from "../api";
import type { ParamDraft, SweepParameterInfo } from "./types";

export function blankParam(info: SweepParameterInfo | undefined): ParamDraft {
  const v = typeof info?.value === "number" ? info.value : 1;
  const numeric = info?.kind === "number" || info?.kind === "integer";
  return {
    name: info?.name ?? "", mode: numeric ? "linear" : "list",
    list: info?.options ? info.options.join(",") : info?.kind === "boolean" ? "true,false" : String(v),
    lo: numeric ? String(v / 2) : "", hi: numeric ? String(v * 2 || 1) : "", n: "4",
    mu: String(v), sigma: String(Math.abs(v) * 0.1 || 0.01),
  };
}

function boundProblem(info: SweepParameterInfo, value: number): string | null {
  if (info.minimum !== undefined && value < info.minimum) return `${value} is below the minimum ${info.minimum}`;
  if (info.exclusiveMinimum !== undefined && value <= info.exclusiveMinimum) return `${value} must be above ${info.exclusiveMinimum}`;
  if (info.maximum !== undefined && value > info.maximum) return `${value} is above the maximum ${info.maximum}`;
  if (info.exclusiveMaximum !== undefined && value >= info.exclusiveMaximum) return `${value} must be below ${info.exclusiveMaximum}`;
  return null;
}

function number(text: string, what: string): number {
  const value = Number(text);
  if (text.trim() === "" || !Number.isFinite(value)) throw new Error(`${what} is not a number`);
  return value;
}

/** `NAME=VALUES` of a row, or an Error saying what is wrong with it. */
export function assignment(row: ParamDraft, info: SweepParameterInfo | undefined): string {
  if (!info) throw new Error(`choose a parameter`);
  const check = (value: number) => { const p = boundProblem(info, value); if (p) throw new Error(`${info.name}: ${p}`); };
  switch (row.mode) {
    case "list": {
      const entries = row.list.split(",").map((s) => s.trim());
      if (!entries.length || entries.some((s) => !s)) throw new Error(`${info.name}: list the values, separated by commas`);
      if (info.kind === "number" || info.kind === "integer") entries.forEach((s) => check(number(s, s)));
      if (info.options) entries.forEach((s) => { if (!info.options?.includes(s)) throw new Error(`${info.name}: ${s} is not one of ${info.options?.join(", ")}`); });
      return `${info.name}=${entries.join(",")}`;
    }
    case "linear": case "log": {
      const lo = number(row.lo, "from"), hi = number(row.hi, "to"), n = number(row.n, "count");
      if (!Number.isInteger(n) || n < 1) throw new Error(`${info.name}: the range is empty (count ${row.n})`);
      if (row.mode === "log" && (lo <= 0 || hi <= 0)) throw new Error(`${info.name}: a log range needs from, to > 0`);
      check(lo); check(hi);
      return `${info.name}=${lo}:${hi}:${n}${row.mode === "log" ? ":log" : ""}`;
    }
    case "normal": {
      const mu = number(row.mu, "mean"), sigma = number(row.sigma, "sigma");
      if (sigma < 0) throw new Error(`${info.name}: sigma must be ≥ 0`);
      return `${info.name}=normal(${mu},${sigma})`;
    }
    case "uniform": {
      const lo = number(row.lo, "from"), hi = number(row.hi, "to");
      if (!(lo < hi)) throw new Error(`${info.name}: uniform needs from < to`);
      check(lo); check(hi);
      return `${info.name}=uniform(${lo},${hi})`;
    }
  }
}

/** How many runs the rows plan (grid × samples). */
export function plannedRuns(rows: ParamDraft[], samples: number): number {
  let grid = 1;
  let random = false;
  for (const row of rows) {
    if (row.mode === "list") grid *= row.list.split(",").filter((s) => s.trim()).length;
    else if (row.mode === "linear" || row.mode === "log") grid *= Math.max(0, Math.floor(Number(row.n)) || 0);
    else random = true;
  }
  return grid * (random ? samples : 1);
}

/** A copy of the draft with `value` at `path` (keys and list indices). */
export function withValue(spec: ProjectSpec, path: (string | number)[], value: Json): ProjectSpec {
  const copy = JSON.parse(JSON.stringify(spec)) as Record<string, Json>;
  let node: Json = copy;
  for (const key of path.slice(0, -1)) {
    const holder = node as Record<string, Json> & Json[];
    if (holder[key as never] === null || holder[key as never] === undefined) (holder as Record<string, Json>)[key] = {};
    node = holder[key as never];
  }
  (node as Record<string, Json>)[path[path.length - 1]] = value;
  return copy as unknown as ProjectSpec;
}
