// The 3D view's frame budget. viser's client (same origin, in an iframe) renders with
// three.js on the page's main thread; under software WebGL a frame costs tens of ms and
// starves the studio's own input handling. The limiter replaces the iframe window's
// requestAnimationFrame: frames come at most `maxFps` per second (more while the user
// handles the view), none while the view is hidden (another workspace, a background tab,
// scrolled away) — a hidden view resumes where it was on showing again — and never more
// than MAX_DUTY of the thread's time (slow frames space themselves out). viser itself
// renders on demand (only when the scene changed), so an idle view costs nothing.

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

export interface Limiter {
  setVisible(visible: boolean): void;
  setBudget(budget: FrameBudget | null): void;
  /** frames run and frames asked for since the start (for tests and the status tip) */
  counts(): { ran: number; asked: number };
  dispose(): void;
}

type Win = Window & typeof globalThis;

/** Install the limiter in the iframe's window (same origin); null budget = unlimited. */
export function limitFrames(win: Win, budget: FrameBudget | null): Limiter {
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
  let ran = 0;
  let asked = 0;

  const gap = () => {
    if (!current) return 0;
    const active = performance.now() - lastPointer < ACTIVE_MS;
    return Math.max(1000 / (active ? current.activeFps : current.idleFps), lastCost / MAX_DUTY);
  };
  const run = (timestamp: number) => {
    scheduled = false;
    if (!visible || queue.size === 0) return;
    const callbacks = queue;
    queue = new Map();
    const started = performance.now();
    ran += 1;
    callbacks.forEach((callback) => callback(timestamp));
    lastFrame = performance.now();
    lastCost = lastFrame - started;
  };
  const schedule = () => {
    if (scheduled || !visible || queue.size === 0) return;
    scheduled = true;
    const wait = lastFrame + gap() - performance.now();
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

  return {
    setVisible(value: boolean) { visible = value; if (visible) schedule(); },
    setBudget(value: FrameBudget | null) { current = value; schedule(); },
    counts: () => ({ ran, asked }),
    dispose() {
      win.requestAnimationFrame = nativeRequest;
      win.cancelAnimationFrame = nativeCancel;
      for (const type of ["pointermove", "pointerdown", "wheel"]) win.removeEventListener(type, onPointer, { capture: true });
    },
  };
}
