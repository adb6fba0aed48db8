// The 3D view: viser's client in one iframe that lives for the whole page (its WebSocket
// and scene stay), laid over whichever slot shows it — the viewport of "Scene & tasks", or
// the panel beside another workspace — and hidden (its frames paused) when no slot is
// shown. A camera bar frames the scene or the selected element; the selection's gizmo is
// the only one shown in the view.
import { useEffect, useRef, useState } from "react";
import { api } from "../api";
import { DEFAULT_BUDGET, SOFTWARE_LIMITED_DPR, limitFrames, softwareWebGL, type Limiter } from "./throttle";
import "./view.css";

const slots = new Map<string, HTMLElement>();
const listeners = new Set<() => void>();
const notify = () => listeners.forEach((l) => l());

/** A place the 3D view can be shown in (the host lays the iframe over it). */
export function ViewerSlot({ name }: { name: string }) {
  const ref = useRef<HTMLDivElement>(null);
  useEffect(() => {
    const element = ref.current;
    if (!element) return;
    slots.set(name, element);
    notify();
    return () => { if (slots.get(name) === element) slots.delete(name); notify(); };
  }, [name]);
  return <div ref={ref} className="viewer-slot" data-testid={`viewer-slot-${name}`} />;
}

const ELEMENT_KINDS = new Set(["robot", "object", "frame", "vkc", "cc"]);

/** `kind:name` of a studio selection the 3D view knows, else null. */
export function viewElement(selection: { kind: string; name: string } | null): string | null {
  return selection && ELEMENT_KINDS.has(selection.kind) ? `${selection.kind}:${selection.name}` : null;
}

/** How the view runs: `limited` (same origin, frames budgeted on the page's main thread),
 * `isolated` (served from the other loopback name, 127.0.0.1 ⇄ localhost: another site,
 * so the browser runs it in a process of its own, off the page's main thread), or
 * `unlimited` (same origin, no budget: for measuring). ?view=… picks one; the default is
 * isolated when the page is on a loopback name without a token (a token's cookie is not
 * sent to another site), else limited. */
export type ViewMode = "limited" | "isolated" | "unlimited";
const OTHER_LOOPBACK: Record<string, string> = { "127.0.0.1": "localhost", localhost: "127.0.0.1" };

export function viewMode(tokenQuery: string): ViewMode {
  const asked = new URLSearchParams(window.location.search).get("view");
  const canIsolate = !tokenQuery && window.location.hostname in OTHER_LOOPBACK;
  if (asked === "limited" || asked === "unlimited") return asked;
  if (asked === "isolated" && canIsolate) return "isolated";
  return canIsolate && asked !== "limited" ? "isolated" : "limited";
}

function viewerSrc(mode: ViewMode, tokenQuery: string): string {
  // limited (on the page's thread) under software WebGL: fewer pixels (throttle.ts)
  const query = [tokenQuery, mode === "limited" && softwareWebGL() ? `fixedDpr=${SOFTWARE_LIMITED_DPR}` : ""].filter(Boolean).join("&");
  const path = `/viewer/${query ? "?" + query : ""}`;
  if (mode !== "isolated") return path;
  const { protocol, hostname, port } = window.location;
  return `${protocol}//${OTHER_LOOPBACK[hostname]}${port ? ":" + port : ""}${path}`;
}

const PRESETS: [string, string, string][] = [
  ["fit", "Fit", "Frame the whole scene"], ["front", "Front", "Look along −x"],
  ["side", "Side", "Look along +y"], ["top", "Top", "Look down"],
];

/** `unloaded`: the view's page is unloaded (while the session switches project, the viewer
 * client would otherwise rebuild the new scene just before the studio reloads, blocking the
 * page for as long as software WebGL takes, and load it again after). */
export function ViewerHost({ active, selection, tokenQuery, unloaded = false }: { active: string | null; selection: { kind: string; name: string } | null; tokenQuery: string; unloaded?: boolean }) {
  const host = useRef<HTMLDivElement>(null);
  const frame = useRef<HTMLIFrameElement>(null);
  const limiter = useRef<Limiter | null>(null);
  const [, redraw] = useState(0);
  const [follow, setFollow] = useState(true);
  const element = viewElement(selection);
  const [mode] = useState<ViewMode>(() => viewMode(tokenQuery));
  const [src] = useState(() => viewerSrc(mode, tokenQuery));
  const slot = active ? slots.get(active) ?? null : null;

  useEffect(() => {
    const listener = () => redraw((n) => n + 1);
    listeners.add(listener);
    // a slot that registered before this effect ran (a sibling's effects can run first)
    // notified nobody: draw once more to find it
    listener();
    return () => { listeners.delete(listener); };
  }, []);

  // lay the host over the slot, following its size and place
  useEffect(() => {
    const box = host.current;
    if (!box) return;
    if (!slot) { box.style.visibility = "hidden"; return; }
    const place = () => {
      const r = slot.getBoundingClientRect();
      const shown = r.width > 0 && r.height > 0;
      box.style.visibility = shown ? "visible" : "hidden";
      Object.assign(box.style, { left: `${r.left}px`, top: `${r.top}px`, width: `${r.width}px`, height: `${r.height}px` });
      limiter.current?.setVisible(shown && !document.hidden);
    };
    place();
    const observer = new ResizeObserver(place);
    observer.observe(slot);
    window.addEventListener("resize", place);
    const timer = window.setInterval(place, 500); // the layout around may move the slot
    return () => { observer.disconnect(); window.removeEventListener("resize", place); window.clearInterval(timer); };
  }, [slot]);

  useEffect(() => { limiter.current?.setVisible(slot !== null && !document.hidden); }, [slot]);
  useEffect(() => {
    const onVisibility = () => limiter.current?.setVisible(slot !== null && !document.hidden);
    document.addEventListener("visibilitychange", onVisibility);
    return () => document.removeEventListener("visibilitychange", onVisibility);
  }, [slot]);
  useEffect(() => () => limiter.current?.dispose(), []);

  // the selection: its gizmo in the view, and (when following) the camera on it
  useEffect(() => {
    api("PUT", "/api/studio/viewer/selection", { element }).catch(() => undefined);
    if (follow && element) api("POST", "/api/studio/viewer/camera", { preset: "fit", element }).catch(() => undefined);
  }, [element, follow]);

  const installLimiter = () => {
    const win = frame.current?.contentWindow as (Window & typeof globalThis) | null;
    if (!win || mode === "isolated") return; // another site: its own process, not ours to touch
    limiter.current?.dispose();
    try {
      limiter.current = limitFrames(win, mode === "unlimited" ? null : DEFAULT_BUDGET, window);
      limiter.current.setVisible(slot !== null && !document.hidden);
      (window as unknown as { itascViewLimiter?: Limiter }).itascViewLimiter = limiter.current;
    } catch {
      limiter.current = null; // not same-origin: the view runs unlimited in its own process
    }
  };

  const camera = (preset: string, target: string | null) => api("POST", "/api/studio/viewer/camera", { preset, element: target }).catch(() => undefined);
  return (
    <div ref={host} className="viewer-host" data-testid="viewer-host">
      <iframe ref={frame} title="3D view" src={unloaded ? "about:blank" : src} data-testid="viewer" data-mode={mode} onLoad={installLimiter} />
      <div className="camera-bar" data-testid="camera-bar">
        {PRESETS.map(([preset, label, hint]) => <button key={preset} className="small" title={hint} data-testid={`camera-${preset}`} onClick={() => camera(preset, null)}>{label}</button>)}
        <button className="small" disabled={!element} title="Frame the selected element" data-testid="camera-focus" onClick={() => camera("fit", element)}>Focus</button>
        <label className="inline" title="Frame each element selected in the tree"><input type="checkbox" checked={follow} onChange={(e) => setFollow(e.target.checked)} data-testid="camera-follow" /> follow selection</label>
      </div>
    </div>
  );
}

/** The toggle and panel that put the 3D view beside a workspace. */
export function BesideToggle({ on, toggle }: { on: boolean; toggle: () => void }) {
  return <button className={`small beside-toggle ${on ? "active" : ""}`} onClick={toggle} data-testid="toggle-view-beside" title="Show the 3D view beside this workspace (remembered)">{on ? "◧ hide 3D view" : "◧ 3D view beside"}</button>;
}

export function BesidePanel({ width, setWidth }: { width: number; setWidth: (fraction: number) => void }) {
  const drag = (event: React.PointerEvent<HTMLDivElement>) => {
    const move = (e: PointerEvent) => setWidth(1 - e.clientX / window.innerWidth);
    const up = () => { window.removeEventListener("pointermove", move); window.removeEventListener("pointerup", up); };
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
    event.preventDefault();
  };
  return (
    <aside className="beside-view" style={{ flexBasis: `${width * 100}%` }} data-testid="beside-view">
      <div className="beside-splitter" onPointerDown={drag} title="Drag to resize the 3D view" />
      <ViewerSlot name="beside" />
    </aside>
  );
}
