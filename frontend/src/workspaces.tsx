// Workspaces: the studio's main area shows one at a time, chosen in the toolbar. "Scene &
// tasks" (the scene tree, 3D view and inspector) is App's own; every other workspace is a
// component registered here, so a feature (skills, library, teaching) lives in its own
// folder and touches App only through this list.
import type { ComponentType } from "react";
import type { StudioContext } from "./App";
import { LibraryPanel } from "./library/LibraryPanel";
import { TeachWorkspace } from "./teaching/TeachWorkspace";
import { SkillEditor } from "./skills/SkillEditor";
import { CollisionsPanel } from "./collisions/CollisionsPanel";
import { SweepWorkspace } from "./sweep/SweepWorkspace";

export interface WorkspaceProps {
  ctx: StudioContext;
}

export interface Workspace {
  /** stable id, used in the URL hash (#skills) and in test ids (workspace-skills) */
  id: string;
  /** the toolbar label */
  title: string;
  /** tooltip: what the person does there */
  hint: string;
  component: ComponentType<WorkspaceProps>;
}

/** Raised on window by Ctrl+S while the Skills workspace is shown (the skill editor saves). */
export const SAVE_SKILLS_EVENT = "itasc-save-skills";

/** The workspaces beside "Scene & tasks", in toolbar order. */
export const WORKSPACES: Workspace[] = [
  { id: "skills", title: "Skills", hint: "The skill FSMs (composite task and task FSMs): edit states, transitions, actions and monitors; watch the active states live and send events", component: SkillEditor },
  { id: "library", title: "Library", hint: "Task packages: export a task of the project, import a package and bind its roles to object frames", component: LibraryPanel },
  { id: "collisions", title: "Collisions", hint: "Collision pairs: add and remove pairs of a robot link and an object, another robot or itself, with their safety and influence distances; plot their distances live", component: CollisionsPanel },
  { id: "teach", title: "Teach", hint: "Teaching mode: step one tick at a time and read what the tick computed for a task (χf, Jf, y, ẏ°d, A, Wy, each priority level's share of q̇); guided tutorials", component: TeachWorkspace },
  { id: "sweep", title: "Sweep", hint: "Sweeps on Ray: vary gains, weights or uncertain poses over many headless runs of the draft, compare the runs, load the best into the draft", component: SweepWorkspace },
];
