// REST calls to the back end. Errors are {"error": {code, message, path}}; 422 from FastAPI
// validation may also be {"detail": [...]}: both become an ApiError with a field path.

export type Json = null | boolean | number | string | Json[] | { [key: string]: Json };
export type Spec = { [key: string]: Json };

export type Pose = { xyz?: number[]; rpy?: number[] } & { [k: string]: Json };
export interface FrameSpec { name: string; body: string; segment: string; offset?: Pose }
export interface VkcSpec { name: string; o1: string; o2: string; chain?: string; [k: string]: Json | undefined }
export interface CcSpec {
  name: string; vkc?: string | null; priority?: number; outputs?: string[] | null;
  kp?: number | number[]; weights?: number | number[]; active?: boolean;
  trajectory?: { [k: string]: Json } | null; [k: string]: Json | undefined;
}
export interface ProjectSpec {
  name: string; rate_hz?: number; description?: string;
  robots: { name: string; model: string; base?: Pose; q?: number[] | null; [k: string]: unknown }[];
  objects: { name: string; model: string; base?: Pose; [k: string]: unknown }[];
  object_frames: FrameSpec[];
  virtual_kinematic_chains: VkcSpec[];
  constraint_controllers: CcSpec[];
  solver: { name: string; type?: string; [k: string]: Json | undefined };
  [k: string]: unknown;
}

export interface RunStatus {
  state: string; time: number; steps: number; rate_hz: number;
  error: { message: string; tick: number; time: number; kind: string } | null;
}
export interface BodyInfo {
  kind: string; segments: string[]; joints: string[]; velocity_limits: (number | null)[];
  /** joint position limits [rad or m] (null: none) and the model's default positions */
  lower?: (number | null)[]; upper?: (number | null)[]; home?: number[];
}
export interface Catalog {
  robot_models: { name: string; description: string }[];
  object_models: string[]; chains: string[];
  trajectories: Record<string, Record<string, string>>;
  /** solver type → "strict" or "weighted" priorities */
  solvers?: Record<string, string>;
}

/** A solver of the engine's registry (`GET /api/project/solvers`): `solver.type` and what
 * it supports. */
export interface SolverEntry {
  name: string; summary: string; priorities: string;
  joint_velocity_bounds: boolean; inequalities: boolean;
}

export interface ProjectEntry { name: string; open: boolean; description: string }
export interface OpenedProject { name: string; project: ProjectSpec }
export interface SavePreview { before: string; after: string; diff: string }

/** The studio's words for the request fields a server message may name (the API's own
 * names, e.g. `as_name`, mean nothing to a person in the studio). */
const FIELD_WORDS: [RegExp, string][] = [
  [/\bsend update=true\b/g, "tick “replace the imported task”"],
  [/\bupdate=true\b/g, "“replace the imported task”"],
  [/\b(?:body\.)?as_name\b/g, "task name"],
  [/\bbody\.(bind|set)\.([A-Za-z0-9_]+)/g, "$2"],
  [/\bbody\.file\b/g, "package file"],
];

/** A server message in the studio's words (no request-field names, no API routes). */
export function plainMessage(message: string): string {
  let out = message;
  for (const [pattern, words] of FIELD_WORDS) out = out.replace(pattern, words);
  return out.replace(/\s*\((?:GET|POST|PUT|PATCH|DELETE) \/api\/[^)]*\)/g, "");
}

/** The messages of FastAPI's validation errors ({"detail": [{loc, msg}]}), in plain words. */
export function detailMessage(detail: { loc: (string | number)[]; msg: string }[]): string {
  return detail.map((x) => `${plainMessage(String(x.loc[x.loc.length - 1] ?? "")).replace(/_/g, " ")}: ${x.msg}`).join("; ");
}

/** " (at constraint_controllers.2.kp)" when the error's path is a place in the project that
 * its message does not name already; "" for request fields (`to`, `body.as_name`). */
export function errorPlace(error: ApiError): string {
  const p = error.path;
  if (!p || !p.includes(".") || /^(body|query|path)\./.test(p) || error.message.includes(p)) return "";
  return ` (at ${p})`;
}

export class ApiError extends Error {
  constructor(message: string, public status: number, public code: string, public path: string) {
    super(plainMessage(message));
  }
}

const token = new URLSearchParams(window.location.search).get("token");
export const tokenQuery = token ? `token=${encodeURIComponent(token)}` : "";

export async function api<T>(method: string, path: string, body?: unknown): Promise<T> {
  const headers: Record<string, string> = {};
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (token) headers["X-Itasc-Token"] = token;
  let response: Response;
  try {
    response = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch {
    throw new ApiError("the studio's server does not answer", 0, "network", "");
  }
  if (response.status === 204) return undefined as T;
  const text = await response.text();
  let data: unknown = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = text; }
  if (!response.ok) {
    const d = data as { error?: { message: string; code: string; path: string }; detail?: { loc: (string | number)[]; msg: string }[] };
    if (d && d.error) throw new ApiError(d.error.message, response.status, d.error.code, d.error.path ?? "");
    if (d && Array.isArray(d.detail) && d.detail.length) {
      const first = d.detail[0];
      throw new ApiError(detailMessage(d.detail), response.status, "invalid", first.loc.join("."));
    }
    throw new ApiError(`the server refused the request (HTTP ${response.status}${response.statusText ? ` ${response.statusText}` : ""})`, response.status, "http", "");
  }
  return data as T;
}

export function liveUrl(rate = 30): string {
  const proto = window.location.protocol === "https:" ? "wss" : "ws";
  return `${proto}://${window.location.host}/api/live?rate=${rate}${tokenQuery ? "&" + tokenQuery : ""}`;
}
