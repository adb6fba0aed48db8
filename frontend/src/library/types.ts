// Types of the library's back-end routes (backend/routes/packages.py): packages read without
// importing them, the dry run of an import, and the import's answer.
import type { CcSpec, Json, VkcSpec } from "../api";

/** A role of a package: the object frame (o1, o2) or robot (robot) of this project it binds to. */
export interface RoleInfo { description: string; kind: "object_frame" | "robot"; end: string }

/** One parameter of params/schema.json (JSON Schema plus x-unit and x-target). */
export interface ParameterSchema {
  type: string | string[]; default?: Json; minimum?: number; maximum?: number;
  description?: string; "x-unit"?: string; "x-target"?: string; items?: { type: string };
}

/** GET /api/packages, GET /api/packages/{name}, POST /api/packages/inspect */
export interface PackageInfo {
  id: string; source: "project" | "upload"; name: string; version: string; description: string;
  roles: Record<string, RoleInfo>;
  parameters: { properties?: Record<string, ParameterSchema>; [k: string]: unknown };
  defaults: Record<string, Json>;
  /** null: CCs on the joints of the role robot only (a posture task) */
  vkc: { name: string; chain?: string; [k: string]: Json | undefined } | null;
  constraint_controllers: CcSpec[];
  fsm: string | null; readme: string; imported_as: string[];
}

export interface PackageList { packages: PackageInfo[]; problems: { id: string; message: string }[] }

/** A `tasks:` entry of the project file. */
export interface TaskEntry { name: string; package: string; version: string; bind: Record<string, string>; set: Record<string, Json> }

export interface FieldProblem { path: string; message: string }

/** POST /api/packages/check */
export interface ImportCheck {
  valid: boolean; errors: FieldProblem[];
  preview: { entry: TaskEntry; updated_from: string | null; vkc: VkcSpec | null; constraint_controllers: CcSpec[]; fsm: string | null; files: string[] } | null;
}

/** POST /api/packages/import */
export interface ImportedTask { entry: TaskEntry; updated_from: string | null; vkc: VkcSpec | null; tasks: { spec: CcSpec }[]; fsm: string | null }

/** A package the library can import: its details and its zip. */
export interface LibraryPackage { info: PackageInfo; file: Blob; filename: string }
