// The wire types of GET /api/teaching/tick (backend/routes/teaching.py). Non-finite numbers
// (open bounds) arrive as null.

export type Num = number | null;

export interface Closure { residual: number; iterations: number; near_singular: boolean; rcond: number }

export interface TeachingTask {
  name: string; vkc: string | null; priority: number; level: number; level_rows: [number, number];
  feature_names: string[]; feature_units: string[]; chi_f: Num[]; Jf: Num[][]; Jf_rows: string[];
  closure: Closure | null;
  outputs: string[]; output_units: string[]; output_kinds: string[];
  y: Num[]; yd: Num[]; yd_dot: Num[]; error: Num[]; ydot_desired: Num[]; A: Num[][]; wy: Num[];
}

export interface TeachingLevel {
  index: number; priority: number; rows: string[]; A: Num[][]; ydot: Num[]; wy: Num[];
  inequality: boolean[]; ydot_min: Num[]; ydot_max: Num[];
  delta_qdot: Num[]; qdot_cumulative: Num[]; achieved: Num[];
}

export interface TeachingTick {
  tick: number; time: number; steps: number; state: string; stale: boolean; solver: string;
  tasks: string[]; joints: string[]; joint_units: string[];
  q: Num[]; qdot: Num[]; qdot_sum: Num[]; sum_error: number; wq: Num[];
  bounds: { lower: Num[]; upper: Num[] } | null;
  task: TeachingTask; levels: TeachingLevel[]; effect: Num[][]; wq_inner: Num[][];
  closures: Record<string, Closure>;
}

/** Below this magnitude a number is rounding noise of the tick's arithmetic, shown as ≈0. */
export const TINY = 1e-12;

/** How a number is shown in the teaching tables (4 decimals, or 4 significant digits). */
export function fmt(v: Num | undefined): string {
  if (v === null || v === undefined) return "—";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a < TINY) return "≈0";
  if (a >= 1e-3 && a < 1e5) return v.toFixed(4);
  return v.toExponential(3);
}

/** The short name of a stacked joint ("Robot.panda_joint1" → "panda_joint1"). */
export function shortJoint(name: string): string {
  return name.split(".").pop() ?? name;
}
