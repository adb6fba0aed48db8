// The studio's layout as the user arranged it: in which workspaces the 3D view sits beside
// the workspace (Skills, Teach, Library) and how wide it is. Remembered in localStorage.
import { useCallback, useState } from "react";

export const LAYOUT_KEY = "itasc.layout.v1";

export interface ViewLayout {
  /** workspace ids that show the 3D view beside them */
  beside: string[];
  /** width of the 3D view beside a workspace, as a fraction of the window */
  besideWidth: number;
}

const DEFAULT_LAYOUT: ViewLayout = { beside: [], besideWidth: 0.4 };

export function readLayout(): ViewLayout {
  try {
    const data = JSON.parse(window.localStorage.getItem(LAYOUT_KEY) ?? "null") as Partial<ViewLayout> | null;
    if (!data) return DEFAULT_LAYOUT;
    const width = typeof data.besideWidth === "number" ? Math.min(0.75, Math.max(0.2, data.besideWidth)) : DEFAULT_LAYOUT.besideWidth;
    return { beside: Array.isArray(data.beside) ? data.beside.filter((b): b is string => typeof b === "string") : [], besideWidth: width };
  } catch {
    return DEFAULT_LAYOUT;
  }
}

export function useViewLayout() {
  const [layout, setLayout] = useState<ViewLayout>(readLayout);
  const update = useCallback((change: (l: ViewLayout) => ViewLayout) => {
    setLayout((old) => {
      const next = change(old);
      window.localStorage.setItem(LAYOUT_KEY, JSON.stringify(next));
      return next;
    });
  }, []);
  const toggleBeside = useCallback((workspace: string) => update((l) => ({
    ...l, beside: l.beside.includes(workspace) ? l.beside.filter((w) => w !== workspace) : [...l.beside, workspace],
  })), [update]);
  const setBesideWidth = useCallback((fraction: number) => update((l) => ({ ...l, besideWidth: Math.min(0.75, Math.max(0.2, fraction)) })), [update]);
  return { layout, toggleBeside, setBesideWidth };
}
