// Guided tutorials: a side panel a newcomer follows from an open project to a working skill.
// Each step says what to do, outlines the place (by data-testid / data-tree), detects from
// the studio's state (the live frame, the page) when it is done and then offers Next.
//
// The panel lives in its own React root on <body>, so that it stays on screen while the
// person works in any workspace; its state (tutorial, step) is kept in sessionStorage, so
// it survives the reload after opening another project (POST /api/studio/open).
import { useEffect, useState, useSyncExternalStore, type ReactNode } from "react";
import { createRoot, type Root } from "react-dom/client";
import { api, ApiError } from "../api";
import { Term } from "../glossary";
import type { LiveClient } from "../live";

/** What a step's check sees. */
export interface Check {
  live: LiveClient;
  /** the first element matching a CSS selector, or null */
  el: (selector: string) => Element | null;
}

export interface TutorialStep {
  title: string;
  body: ReactNode;
  /** CSS selector of the place to act (outlined while visible) */
  target?: string;
  /** the workspace the target is in ("design" = Scene & tasks, "teach") */
  workspace?: string;
  /** whether the step is done (polled); no check: a reading step, Next at once */
  done?: (c: Check) => boolean;
  /** what the step waits for, while it is not done */
  waiting?: string;
  /** a button the panel offers (sending an event the studio has no button for) */
  action?: { label: string; testid: string; run: () => Promise<unknown> };
}

export interface Tutorial { id: string; title: string; project: string; summary: string; steps: TutorialStep[] }

const state = (c: Check) => c.live.frame?.state ?? "";
const fsm = (c: Check) => c.live.frame?.fsm ?? [];
const errorNorm = (c: Check, task: string) => {
  const e = c.live.frame?.tasks[task]?.e ?? [];
  return e.length ? Math.sqrt(e.reduce((s, v) => s + v * v, 0)) : Infinity;
};
const sendEvent = (name: string) => () => api("POST", "/api/events", { name });

export const TUTORIALS: Tutorial[] = [
  {
    id: "trace_line", project: "trace_line", title: "Your first task: trace a line",
    summary: "The manual's first application: a Panda traces a 30 cm line 5 cm above a table. Select the CC, read its VKC, start, watch the error, tune Kp, then step one tick and read the matrices.",
    steps: [
      {
        title: "Select the constraint-controller", workspace: "design", target: '[data-tree="cc:CC_TraceLine"]',
        body: <>In <b>Scene &amp; tasks</b>, click <b>CC_TraceLine</b> in the tree (under Tasks). A <Term term="cc">CC</Term> picks <Term term="output">outputs y</Term> of a <Term term="vkc">VKC</Term> and controls them to the desired values of its trajectory.</>,
        done: (c) => Boolean(c.el('[data-tree="cc:CC_TraceLine"].selected')), waiting: "click CC_TraceLine in the tree",
      },
      {
        title: "Read what its VKC is", workspace: "design", target: '[data-tree="vkc:VKC_TraceLine"]',
        body: <>Click <b>VKC_TraceLine</b>. It is a <i>cartesian</i> chain from the tool (<Term term="object frame">object frame</Term> endEffector_robot) to the table top: six virtual joints x, y, z [m], rx, ry, rz [rad] — the <Term term="feature coordinates">feature coordinates χf</Term>, the table centre seen from the tool. The CC constrains all six with <Term term="kp">Kp</Term> = 10 1/s; its line trajectory moves y from −0.15 to 0.15 m and back while z stays 0.05 m.</>,
        done: (c) => Boolean(c.el('[data-tree="vkc:VKC_TraceLine"].selected')), waiting: "click VKC_TraceLine in the tree",
      },
      {
        title: "Press Start", target: '[data-testid="start"]',
        body: <>Press <b>▶ Start</b> in the toolbar. Each <Term term="tick">tick</Term> (500 per second) closes the VKC's <Term term="loop closure">loop</Term>, evaluates the CC's <Term term="ydot desired">ẏ°d = ẏd + Kp (yd − y)</Term> and the <Term term="solver">solver</Term> turns A q̇ = ẏ°d into joint velocities.</>,
        done: (c) => state(c) === "running", waiting: "the session is not running yet",
      },
      {
        title: "Watch the error stay small", workspace: "design", target: ".plots",
        body: <>The plots show y and yd of the CC and the error norm ‖yd − y‖. The robot starts on the line, so after the first second the error stays below a millimetre while the tool moves: the constraint is met.</>,
        done: (c) => state(c) === "running" && (c.live.frame?.t ?? 0) > 1 && errorNorm(c, "CC_TraceLine") < 1e-3, waiting: "running for 1 s with ‖e‖ < 1 mm",
      },
      {
        title: "Tune Kp", workspace: "design", target: '[data-testid="kp-slider"]',
        body: <>With CC_TraceLine selected, drag the <b>Kp</b> slider in the inspector (live tuning: the running session takes it on the next tick). A lower Kp lets the error grow, a higher one pulls it back faster: e(t) = e(0) exp(−Kp t).</>,
        done: (c) => { const kp = c.live.frame?.tasks.CC_TraceLine?.kp?.[0]; return kp !== undefined && Math.abs(kp - 10) > 1e-9; }, waiting: "Kp is still 10 (select CC_TraceLine to see the slider)",
      },
      {
        title: "Look at the FSM states", target: '[data-testid="fsm"]',
        body: <>The status bar lists the active states of the <Term term="skill">skill</Term>'s FSMs. trace_line has no skill files: it shows “FSM: —”, and the CC runs because the project marks it <code>active: true</code> (<Term term="wy">Wy_global</Term> = 1). The laser_tracing tutorial has three FSM levels.</>,
      },
      {
        title: "Step one tick and read the matrices", workspace: "teach", target: '[data-testid="teach-step"]',
        body: <>Open <b>Teach</b> and press <b>▸ Step 1 tick</b> (it pauses the run). Read χf, <Term term="jf">Jf</Term>, y, yd, ẏ°d, the CC's rows of <Term term="a">A</Term> (one column per joint) and what the priority level <Term term="contribution">contributed</Term> to q̇.</>,
        done: (c) => state(c) === "paused" && Boolean(c.el('[data-testid="teach-a"]')), waiting: "step one tick in Teach",
      },
      {
        title: "Done: a working task", body: <>You ran, tuned and inspected a working iTaSC application. Next: the laser_tracing tutorial, where a skill switches tasks on and off.</>,
      },
    ],
  },
  {
    id: "laser_tracing", project: "laser_tracing", title: "A composite task: laser tracing",
    summary: "Two Pandas with laser pointers: a circle on a table, a square on a barrel. Follow the composite-task FSM from TraceFigureOnTable to HoldStill with the e_next event, then see three priority levels at work.",
    steps: [
      {
        title: "Select the table task", workspace: "design", target: '[data-tree="cc:CC_LaserOnTable"]',
        body: <>Click <b>CC_LaserOnTable</b>. Its VKC is a <i>laser_on_plane</i> chain from the table top to the left laser: the spot's x, y on the table, the beam's angles and its length d. This CC constrains x, y at <Term term="priority">priority</Term> 2; CC_TableDistance keeps d in [0.15, 0.45] m at priority 1 as a <Term term="range output">range output</Term>.</>,
        done: (c) => Boolean(c.el('[data-tree="cc:CC_LaserOnTable"].selected')), waiting: "click CC_LaserOnTable in the tree",
      },
      {
        title: "The composite task", target: '[data-testid="fsm"]',
        body: <>The <Term term="composite task">composite-task</Term> FSM (skills/composite_task.yaml) runs TraceFigureOnTable → TraceFigureOnTableAndBarrel → HoldStill; it moves on by itself after 6 s and after 10 s more (timed transitions), and the <Term term="event">event</Term> <b>e_next</b> moves it on early. Its states send events to the task FSMs TraceOnTable and TraceOnBarrel, which start the generators and ramp the weights. The timers count simulated time, which stands still while the run is paused: pause (❚❚) whenever you want to read, Start resumes.</>,
      },
      {
        title: "Press Start", target: '[data-testid="start"]',
        body: <>Press <b>▶ Start</b>. The <Term term="supervisor">supervisor</Term> starts the application and iTaSC FSMs; the status bar shows <b>itasc:TraceFigureOnTable</b>.</>,
        done: (c) => fsm(c).includes("itasc:TraceFigureOnTable"), waiting: "the composite task is not in TraceFigureOnTable yet",
      },
      {
        title: "Watch the circle", workspace: "design", target: ".plots",
        body: <>Pick CC_LaserOnTable in the plots' task list: the spot follows the circle (r = 0.1 m) within a millimetre once the speed has ramped up.</>,
        done: (c) => (c.live.frame?.tasks.CC_LaserOnTable?.active ?? false) && errorNorm(c, "CC_LaserOnTable") < 1e-3 && (c.live.frame?.t ?? 0) > 1.5, waiting: "‖e‖ of CC_LaserOnTable below 1 mm",
      },
      {
        title: "Send e_next", target: '[data-testid="fsm"]',
        action: { label: "send e_next", testid: "tutorial-send-e_next", run: sendEvent("e_next") },
        body: <>Send the external event <b>e_next</b> (the button below). The composite task goes to <b>TraceFigureOnTableAndBarrel</b>; TraceOnBarrel starts the square on the barrel. (If the status bar shows it already, the 6 s timer was quicker: Reset and Start to see e_next do it.)</>,
        done: (c) => fsm(c).some((s) => s === "itasc:TraceFigureOnTableAndBarrel" || s === "itasc:HoldStill"), waiting: "itasc:TraceFigureOnTableAndBarrel",
      },
      {
        title: "Both lasers trace", target: '[data-testid="fsm"]',
        body: <>TraceOnBarrel is in <b>TraceSquareOnBarrel</b>: CC_LaserOnBarrel's weight ramps up while the right arm's posture weight fades to 0.001, so the joint velocities do not jump.</>,
        done: (c) => fsm(c).includes("TraceOnBarrel:TraceSquareOnBarrel") || fsm(c).includes("itasc:HoldStill"), waiting: "TraceOnBarrel:TraceSquareOnBarrel",
      },
      {
        title: "e_next again: HoldStill",
        action: { label: "send e_next", testid: "tutorial-send-e_next", run: sendEvent("e_next") },
        target: '[data-testid="fsm"]',
        body: <>Send <b>e_next</b> once more (or let the 10 s timer do it): <b>HoldStill</b> stops the generators; the tasks stay active and hold the spots where they are.</>,
        done: (c) => fsm(c).includes("itasc:HoldStill"), waiting: "itasc:HoldStill",
      },
      {
        title: "Three priority levels at work", workspace: "teach", target: '[data-testid="teach-step"]',
        body: <>In <b>Teach</b> press <b>▸ Step 1 tick</b> and pick CC_LaserOnTable: level 1 holds the beam-length ranges, level 2 the figures, level 3 the postures. The contributions table shows each level's Δq̇, and the <Term term="null space">null-space</Term> table shows that level 3 does not disturb level 2.</>,
        done: (c) => state(c) === "paused" && Boolean(c.el('[data-testid="teach-contrib"]')), waiting: "step one tick in Teach",
      },
      { title: "Done: a working skill", body: <>You followed a skill through its composite-task FSM and saw how the solver's priorities share the robots' joints.</> },
    ],
  },
  {
    id: "dynamics", project: "trace_line_mujoco", title: "Why a high Kp is dangerous",
    summary: "trace_line on a Panda with dynamics (MuJoCo): a joint servo tracks the commanded velocities 4 ms late. Raise Kp from 10 to 200 and watch the loop oscillate; the plots show why.",
    steps: [
      {
        title: "A robot with dynamics", workspace: "design", target: '[data-tree="cc:CC_TraceLine"]',
        body: <>This is trace_line's task, but the Panda is simulated by MuJoCo (its driver is <code>mujoco</code>): masses, inertias, gravity and torque limits from its URDF, and a joint servo (10 Hz) that gets the solver's q̇ <b>4 ms</b> after it was sent. With the ideal robot of trace_line a higher <Term term="kp">Kp</Term> only makes the error decay faster; here it does not. Click <b>CC_TraceLine</b>.</>,
        done: (c) => Boolean(c.el('[data-tree="cc:CC_TraceLine"].selected')), waiting: "click CC_TraceLine in the tree",
      },
      {
        title: "Press Start", target: '[data-testid="start"]',
        body: <>Press <b>▶ Start</b>. At Kp = 10 1/s the line is traced within a fraction of a millimetre, as on the ideal robot.</>,
        done: (c) => state(c) === "running" && (c.live.frame?.t ?? 0) > 1 && errorNorm(c, "CC_TraceLine") < 1e-3, waiting: "running for 1 s with ‖e‖ < 1 mm",
      },
      {
        title: "Raise Kp to 200", workspace: "design", target: '[data-testid="kp-field"]',
        body: <>Type <b>200</b> into the Kp field of the inspector's live tuning (or drag the slider up in steps: its range grows with Kp). Each tick the CC now asks to remove Kp·Δt = 200 × 0.002 s = 40 % of the error.</>,
        done: (c) => (c.live.frame?.tasks.CC_TraceLine?.kp?.[0] ?? 0) >= 150, waiting: "Kp below 150",
      },
      {
        title: "Watch it oscillate", workspace: "design", target: ".plots",
        body: <>The error plot swings and grows, and the joint-velocity plot with it, until the joints run into their torque and velocity limits. Why: a correction reaches the joints only after the delay (2 ticks) and the servo's lag, so the corrections of the ticks before are still in flight when the next one is computed, and together they overshoot. For an error that obeys e<sub>k+1</sub> = e<sub>k</sub> − Kp·Δt·e<sub>k−d</sub> (a delay of d ticks) the loop is stable only while Kp·Δt &lt; 2 sin(π / (2(2d+1))): 1 without delay, 0.62 for d = 2, 0.45 for d = 3. At 0.4 the servo's own lag takes the rest of the margin. Without the delay (driver option <code>command_delay: 0</code>) the same Kp tracks well.</>,
        done: (c) => state(c) === "running" && errorNorm(c, "CC_TraceLine") > 5e-3, waiting: "‖e‖ above 5 mm",
      },
      {
        title: "Back to a safe gain", target: '[data-testid="reset"]',
        body: <>Press <b>Reset</b> (the robot goes back to its start pose and Kp to the project's 10), then Start again: the error stays small. A gain that is safe on the ideal robot is not on a real one: tune it on a model with the robot's dynamics and delays.</>,
        done: (c) => { const kp = c.live.frame?.tasks.CC_TraceLine?.kp?.[0]; return kp !== undefined && kp <= 20; }, waiting: "Kp still high (Reset)",
      },
      { title: "Done: dynamics and delay", body: <>You saw a controller that is stable on an ideal velocity-resolved robot oscillate on a robot with dynamics and a 4 ms delay, and why: Kp·Δt against the delay.</> },
    ],
  },
];

// ------------------------------------------------------------------------------ the store
interface Progress { id: string; step: number }
const STORAGE = "itasc-tutorial";
let progress: Progress | null = (() => {
  try { const raw = window.sessionStorage.getItem(STORAGE); return raw ? (JSON.parse(raw) as Progress) : null; } catch { return null; }
})();
const listeners = new Set<() => void>();
let liveClient: LiveClient | null = null;
let root: Root | null = null;

function setProgress(next: Progress | null): void {
  progress = next;
  try { if (next) window.sessionStorage.setItem(STORAGE, JSON.stringify(next)); else window.sessionStorage.removeItem(STORAGE); } catch { /* private mode */ }
  for (const fn of listeners) fn();
}

function mount(live: LiveClient): void {
  liveClient = live;
  if (root) return;
  const host = document.createElement("div");
  host.id = "tutorial-root";
  document.body.appendChild(host);
  root = createRoot(host);
  root.render(<TutorialPanel />);
}

/** Start tutorial ``id`` at its first step (the panel appears). */
export function startTutorial(id: string, live: LiveClient): void {
  mount(live);
  setProgress({ id, step: 0 });
}

/** Show the panel again after a reload if a tutorial was under way. */
export function resumeTutorial(live: LiveClient): void {
  if (progress) mount(live);
}

function currentWorkspace(): string { return window.location.hash.replace(/^#/, "") || "design"; }
/** Switch workspace with the toolbar's own tab (App keeps the URL hash). */
function goTo(workspace: string): void {
  const tab = document.querySelector<HTMLElement>(`[data-testid="workspace-${workspace}"]`);
  if (tab) tab.click(); else window.location.hash = workspace;
}
const WORKSPACE_TITLES: Record<string, string> = { design: "Scene & tasks", teach: "Teach" };

function TutorialPanel() {
  const p = useSyncExternalStore((fn) => { listeners.add(fn); return () => { listeners.delete(fn); }; }, () => progress);
  const [, setTick] = useState(0);
  const [doneSteps, setDoneSteps] = useState<Set<string>>(new Set());
  const [rect, setRect] = useState<DOMRect | null>(null);
  const [note, setNote] = useState<string | null>(null);
  const tutorial = p ? TUTORIALS.find((t) => t.id === p.id) : undefined;
  const step = tutorial && p ? tutorial.steps[Math.min(p.step, tutorial.steps.length - 1)] : undefined;
  const key = p ? `${p.id}:${p.step}` : "";

  useEffect(() => {
    if (!step) return;
    const timer = window.setInterval(() => {
      setTick((n) => n + 1);
      const live = liveClient;
      if (live && step.done && !doneSteps.has(key)) {
        const check: Check = { live, el: (s) => document.querySelector(s) };
        try { if (step.done(check)) setDoneSteps((d) => new Set(d).add(key)); } catch { /* not there yet */ }
      }
      const target = step.target ? document.querySelector(step.target) : null;
      const r = target?.getBoundingClientRect();
      setRect(r && r.width > 0 && r.height > 0 ? r : null);
    }, 300);
    return () => window.clearInterval(timer);
  }, [step, key, doneSteps]);
  useEffect(() => setNote(null), [key]);

  if (!tutorial || !p || !step) return null;
  const project = liveClient?.hello?.project ?? "";
  const wrongProject = project !== "" && project !== tutorial.project;
  const done = !step.done || doneSteps.has(key);
  const last = p.step >= tutorial.steps.length - 1;
  const elsewhere = step.workspace && step.workspace !== currentWorkspace();

  const openProject = async () => {
    setNote(`opening ${tutorial.project}…`);
    try {
      await api("POST", "/api/studio/open", { path: tutorial.project });
      window.location.hash = "teach";
      window.location.reload();
    } catch (e) {
      const missing = e instanceof ApiError && (e.status === 404 || e.status === 405);
      setNote(missing
        ? `This server cannot open ${tutorial.project} (${e instanceof Error ? e.message : ""}). Start the studio on it: itasc-studio serve projects/${tutorial.project}`
        : `could not open ${tutorial.project}: ${e instanceof Error ? e.message : String(e)}`);
    }
  };

  return (
    <>
      {rect && !wrongProject && <div className="tutorial-highlight" data-testid="tutorial-highlight" style={{ left: rect.left - 4, top: rect.top - 4, width: rect.width + 8, height: rect.height + 8 }} />}
      <div className="tutorial-panel" role="dialog" aria-label="Tutorial" data-testid="tutorial">
        <div className="tutorial-head">
          <b>{tutorial.title}</b>
          <button className="small" onClick={() => setProgress(null)} aria-label="close the tutorial" data-testid="tutorial-close">✕</button>
        </div>
        {wrongProject ? (
          <div data-testid="tutorial-wrong-project">
            <p>This tutorial is built on the example project <b>{tutorial.project}</b>; the studio has <b>{project}</b> open.</p>
            <p>Open it here (the running session switches; unsaved edits of the draft are lost), or start the studio on it: <code>itasc-studio serve projects/{tutorial.project}</code>.</p>
            <button className="small primary" onClick={openProject} data-testid="tutorial-open-project">Open {tutorial.project}</button>
            {note && <p className="muted" data-testid="tutorial-note">{note}</p>}
          </div>
        ) : (
          <>
            <div className="muted" data-testid="tutorial-progress">step {p.step + 1} of {tutorial.steps.length}</div>
            <h4 data-testid="tutorial-step-title">{step.title}</h4>
            <div className="tutorial-body">{step.body}</div>
            {elsewhere && <button className="small" onClick={() => goTo(step.workspace ?? "design")} data-testid="tutorial-go">Go to {WORKSPACE_TITLES[step.workspace ?? ""] ?? step.workspace}</button>}
            {step.action && <button className="small" onClick={() => { step.action?.run().catch((e: unknown) => setNote(e instanceof Error ? e.message : String(e))); }} data-testid={step.action.testid}>{step.action.label}</button>}
            <div className={done ? "tutorial-status ok" : "tutorial-status"} data-testid="tutorial-status">{step.done ? (done ? "✓ done" : `waiting: ${step.waiting ?? "…"}`) : "read, then Next"}</div>
            {note && <p className="muted" data-testid="tutorial-note">{note}</p>}
            <div className="buttons">
              <button className="small" disabled={p.step === 0} onClick={() => setProgress({ id: p.id, step: p.step - 1 })} data-testid="tutorial-back">Back</button>
              {last
                ? <button className="small primary" onClick={() => setProgress(null)} data-testid="tutorial-finish">Finish</button>
                : <button className="small primary" disabled={!done} onClick={() => setProgress({ id: p.id, step: p.step + 1 })} data-testid="tutorial-next">Next</button>}
            </div>
          </>
        )}
      </div>
    </>
  );
}
