// Types of the skill editor's API (/api/skills/*): the skill files as a model, the
// engine's catalogue, and validation issues. They mirror backend/routes/skills.py and
// studio/skills/skill_model.py.
import type { Json } from "../api";

export interface SkillAction { action: string; args: { [key: string]: Json } }
export interface SkillTransition {
  target: string | null; event: string | null; when_all: string[]; after: number | null;
  guard: string | null; actions: SkillAction[];
}
export interface SkillState {
  name: string; initial: string | null; final: boolean;
  /** an intended end: the FSM rests here on purpose (done, not stuck; raises no e_done) */
  end?: boolean;
  entry: SkillAction[]; exit: SkillAction[]; do: SkillAction[];
  states: SkillState[]; transitions: SkillTransition[];
}
export interface SkillMonitor { name: string; when: string; raise: string; state: string | null }
export type MachineKind = "composite_task" | "task";
export interface SkillMachine {
  file: string; kind: MachineKind; name: string; task: string | null; initial: string | null;
  external_events: string[]; priority_events: string[];
  states: SkillState[]; transitions: SkillTransition[]; monitors: SkillMonitor[];
}

export interface ElementRef { machine: string; state: string | null; transition: number | null; monitor: number | null }
export interface SkillIssue {
  severity: "error" | "warning"; message: string; file: string;
  line: number | null; column: number | null; element: ElementRef;
}

export interface ActionParameter { name: string; type: "event" | "task" | "number" | "numbers" | "trajectory" | "value"; required: boolean; default: Json }
export interface ActionInfo { name: string; doc: string; parameters: ActionParameter[] }
export interface LifecycleTransition { event: string | null; when_all: string[]; after: number | null; target: string | null }
export interface LifecycleMachine {
  name: string; level: string; initial: string | null;
  states: { name: string; transitions: LifecycleTransition[] }[]; transitions: LifecycleTransition[];
}
export interface SkillEvents {
  external: string[]; sent: { event: string; machine: string; state: string | null }[];
  monitors: { event: string; machine: string; monitor: string }[]; lifecycle: string[];
  per_task: Record<string, string[]>; priority: string[];
  listened: { event: string; machine: string; state: string | null }[]; known: string[];
}
export interface SkillCatalogue {
  actions: ActionInfo[]; trajectories: Record<string, { required: string[]; optional: string[] }>;
  lifecycle: LifecycleMachine[]; tasks: Record<string, string[]>; features: string[]; joints: string[];
  events: SkillEvents;
}
export interface SkillsDocument { folder: string; machines: SkillMachine[]; issues: SkillIssue[] }
export interface ValidationAnswer { valid: boolean; issues: SkillIssue[]; events: SkillEvents }
export interface SaveAnswer { written: string[]; machines: SkillMachine[]; issues: SkillIssue[]; reloaded: boolean }

/** What is selected in the editor: the machine, a state, a transition or a monitor. */
export type SkillSelection =
  | { kind: "machine" }
  | { kind: "state"; name: string }
  | { kind: "transition"; state: string | null; index: number }
  | { kind: "monitor"; index: number };
