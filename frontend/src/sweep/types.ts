// What the sweep routes answer (backend/routes/sweeps.py).
import type { Json } from "../api";

/** A value of the project a sweep can vary (POST /api/sweeps/parameters). */
export interface SweepParameterInfo {
  name: string; full: string; path: (string | number)[]; value: Json;
  kind: "number" | "integer" | "boolean" | "choice"; unit: string;
  minimum?: number; exclusiveMinimum?: number; maximum?: number; exclusiveMaximum?: number; options?: string[];
}

export interface SweepRow {
  run: number; params: Record<string, Json>; objective: number | null; error: string; cells: Record<string, string>;
}

export interface SweepStatus {
  id: number; state: "starting" | "running" | "done" | "cancelled" | "failed";
  planned: number; done: number; failed: number;
  parameters: { name: string; full: string; path: (string | number)[]; values: string }[];
  objective: string | null; rows: SweepRow[]; best: SweepRow | null;
  summary: Record<string, Json> | null; error: string; out: string;
}

/** One parameter row of the form: what to vary and how. */
export interface ParamDraft {
  name: string;
  mode: "list" | "linear" | "log" | "normal" | "uniform";
  list: string; lo: string; hi: string; n: string; mu: string; sigma: string;
}
