// Workspaces: the studio's main area shows one at a time, chosen in the toolbar. "Scene &
// tasks" (the scene tree, 3D view and inspector) is App's own; every other workspace is a
// component registered here, so a feature (skills, library, teaching) lives in its own
// folder and touches App only through this list.
import type { ComponentType } from "react";
import type { StudioContext } from "./App";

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

/** The workspaces beside "Scene & tasks", in toolbar order. */
export const WORKSPACES: Workspace[] = [
];
