// The 3D view's frame budget. viser's client (same origin, in an iframe) renders with
// three.js on the page's main thread; under software WebGL a frame costs tens of ms and
// starves the studio's own input handling. The limiter replaces the iframe window's
// requestAnimationFrame: frames come at most `maxFps` per second (more while the user
// handles the view), none while the view is hidden (another workspace, a background tab,
// scrolled away) — a hidden view resumes where it was on showing again — and never more
// than MAX_DUTY of the thread's time (slow frames space themselves out). viser itself
// renders on demand (only when the scene changed), so an idle view costs nothing.
//
// Two things keep the studio's input first. A frame's cost is measured up to the first
// task after it, not only its callbacks: WebGL hands its work on (the canvas is committed
// and, under software WebGL, the GPU process's backlog felt) after the callbacks return,
// so counting the callbacks alone let slow frames come back to back. And an input on the
// studio's page (a press, a key, the wheel) holds the view's frames for INPUT_HOLD_MS, so
// the page's answer to it (React's update, layout, paint) never waits behind a frame.

export interface FrameBudget {
  /** frames per second while nobody touches the view */
  idleFps: number;
  /** frames per second while the pointer moves or drags in the view (orbiting) */
  activeFps: number;
}

export const DEFAULT_BUDGET: FrameBudget = { idleFps: 12, activeFps: 30 };
/** the pointer counts as handling the view this long after its last event [ms] */
const ACTIVE_MS = 1200;
/** the largest share of the main thread's time the view's frames may take: after a frame
 * of d ms the next one waits at least d / MAX_DUTY − d (a 100 ms software-GL frame: 300 ms) */
export const MAX_DUTY = 0.25;
/** no view frame starts this long after an input on the studio's page [ms] */
export const INPUT_HOLD_MS = 1000;
const INPUT_EVENTS = ["pointerdown", "pointerup", "keydown", "wheel", "input"] as const;

/** Whether this browser draws WebGL in software (SwiftShader, llvmpipe: no GPU), from the
 * renderer's name; false when it cannot tell. */
export function softwareWebGL(): boolean {
  try {
    const gl = document.createElement("canvas").getContext("webgl");
    if (!gl) return false;
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)).toLowerCase() : "";
    gl.getExtension("WEBGL_lose_context")?.loseContext();
    return ["swiftshader", "llvmpipe", "softpipe", "software"].some((s) => name.includes(s));
  } catch {
    return false;
  }
}

/** The view's pixel ratio on the page's thread under software WebGL: a quarter of the
 * pixels to shade (viser's fixedDpr), on a thread the studio shares. */
export const SOFTWARE_LIMITED_DPR = 0.5;

export interface Limiter {
  setVisible(visible: boolean): void;
  setBudget(budget: FrameBudget | null): void;
  /** frames run, frames asked for, and frames held back for the page's input since the
   * start (for tests and the status tip) */
  counts(): { ran: number; asked: number; held: number };
  dispose(): void;
}

type Win = Window & typeof globalThis;

/** Install the limiter in the iframe's window (same origin); null budget = unlimited.
 * `page`: the studio's window, whose inputs hold the view's frames (budgeted only). */
export function limitFrames(win: Win, budget: FrameBudget | null, page: Window | null = null): Limiter {
  const nativeRequest = win.requestAnimationFrame.bind(win);
  const nativeCancel = win.cancelAnimationFrame.bind(win);
  let queue = new Map<number, FrameRequestCallback>();
  let nextId = 1_000_000; // apart from the native ids handed out before the install
  let visible = true;
  let current = budget;
  let scheduled = false;
  let lastFrame = 0;
  let lastCost = 0;
  let lastPointer = -Infinity;
  let lastInput = -Infinity;
  let ran = 0;
  let asked = 0;
  let held = 0;

  const gap = () => {
    if (!current) return 0;
    const active = performance.now() - lastPointer < ACTIVE_MS;
    return Math.max(1000 / (active ? current.activeFps : current.idleFps), lastCost / MAX_DUTY);
  };
  /** when the next frame may start: its gap after the last one, and never within
   * INPUT_HOLD_MS of an input on the studio's page */
  const nextStart = () => (current ? Math.max(lastFrame + gap(), lastInput + INPUT_HOLD_MS) : 0);
  // the first task after a frame: the frame's cost runs up to it (see the top)
  const after = new win.MessageChannel();
  let frameStarted = 0;
  after.port1.onmessage = () => {
    lastFrame = performance.now();
    lastCost = lastFrame - frameStarted;
  };
  const run = (timestamp: number) => {
    scheduled = false;
    if (!visible || queue.size === 0) return;
    const wait = nextStart() - performance.now();
    if (wait > 1) { // an input came since this frame was scheduled: the page goes first
      held += 1;
      scheduled = true;
      win.setTimeout(() => nativeRequest(run), wait);
      return;
    }
    const callbacks = queue;
    queue = new Map();
    frameStarted = performance.now();
    ran += 1;
    callbacks.forEach((callback) => callback(timestamp));
    lastFrame = performance.now();
    lastCost = lastFrame - frameStarted;
    after.port2.postMessage(null);
  };
  const schedule = () => {
    if (scheduled || !visible || queue.size === 0) return;
    scheduled = true;
    const wait = nextStart() - performance.now();
    if (wait <= 1) nativeRequest(run);
    else win.setTimeout(() => nativeRequest(run), wait);
  };
  win.requestAnimationFrame = (callback: FrameRequestCallback): number => {
    const id = nextId++;
    asked += 1;
    queue.set(id, callback);
    schedule();
    return id;
  };
  win.cancelAnimationFrame = (id: number) => { queue.delete(id); };
  const onPointer = () => { lastPointer = performance.now(); };
  for (const type of ["pointermove", "pointerdown", "wheel"]) win.addEventListener(type, onPointer, { passive: true, capture: true });
  const onPageInput = () => { if (current) lastInput = performance.now(); };
  if (page) for (const type of INPUT_EVENTS) page.addEventListener(type, onPageInput, { passive: true, capture: true });

  return {
    setVisible(value: boolean) { visible = value; if (visible) schedule(); },
    setBudget(value: FrameBudget | null) { current = value; schedule(); },
    counts: () => ({ ran, asked, held }),
    dispose() {
      win.requestAnimationFrame = nativeRequest;
      win.cancelAnimationFrame = nativeCancel;
      for (const type of ["pointermove", "pointerdown", "wheel"]) win.removeEventListener(type, onPointer, { capture: true });
      if (page) for (const type of INPUT_EVENTS) page.removeEventListener(type, onPageInput, { capture: true });
      after.port1.close();
    },
  };
}
