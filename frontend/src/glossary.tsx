// The iTaSC vocabulary, in one place: <Term term="vkc">VKC</Term> anywhere in the studio shows
// the definition on hover and opens the glossary at that entry on click.
import { useEffect, useState, type ReactNode } from "react";

export interface GlossaryEntry { term: string; short: string; text: string; symbol?: string }

/** The glossary (ITASC-NOTES.md and the iTaSC 2.0 manual), keyed by a lower-case id. */
export const GLOSSARY: Record<string, GlossaryEntry> = {
  scene: { term: "Scene", short: "the world: robots, objects and their object frames", text: "The scene holds every robot and object with its pose in the world frame, and the object frames attached to them. Each tick it computes every object frame's pose T_world_o and Jacobian from the robots' joint positions q." },
  "object frame": { term: "Object frame", short: "a frame on a robot link or an object, where a task acts", text: "A frame rigidly attached to a segment (link) of a robot or an object, at a fixed offset. Tasks are specified between two object frames o1 and o2 (for example the tool tip and a frame on the table)." },
  vkc: { term: "VKC (virtual kinematic chain)", short: "a chain of virtual joints from o1 to o2: its joints are the feature coordinates", symbol: "χf", text: "The virtual kinematic chain closes the loop robot → o1 → … → o2 → world. Its joints χf are the feature coordinates: the relative motion of o2 with respect to o1 expressed in numbers a task can constrain (x, y, z, distances, angles). Its Jacobian Jf maps χ̇f to the relative twist; the loop closure gives χ̇f = Jf⁻¹ J_rel q̇." },
  "feature coordinates": { term: "Feature coordinates", short: "the VKC's joint values χf", symbol: "χf", text: "The joint values of the virtual kinematic chain: the task-relevant relative position and orientation between the two object frames." },
  "uncertainty coordinates": { term: "Uncertainty coordinates", short: "unknown geometry the task estimates", symbol: "χu", text: "Coordinates of the scene that are not known exactly (an object's position on the table, a robot base). They enter the loop closure through Ju and are estimated from measurements z = h(q, χf, χu)." },
  im: { term: "IM (input model)", short: "a model of what the robot does with the commanded q̇", text: "The robot (input) model: how the commanded joint velocities become motion. In simulation the robot integrates q̇ within its limits." },
  cc: { term: "CC (constraint-controller)", short: "constrains outputs y of a VKC (or joints) and controls them to yd", symbol: "y = Cf χf + Cq q", text: "A constraint-controller picks outputs y of a VKC's feature coordinates (or the robot joints), a desired value yd from a trajectory generator, and a control law ẏ°d = ẏd + Kp (yd − y). An output may be an equality or a range ymin ≤ y ≤ ymax. Its weights Wy and priority tell the solver how to trade it off against other constraints." },
  solver: { term: "Solver", short: "turns every CC's constraint A q̇ = ẏ°d into joint velocities q̇", symbol: "A q̇ = ẏ°d", text: "Stacks the constraints of all active CCs by priority level and solves for q̇: the WDLS solver (weighted damped least squares, strict priorities by null-space projection), the weighted QP (one QP, level 1 hard) or the cascade QP (one QP per level). Lower levels act only in what the higher levels leave free." },
  priority: { term: "Priority", short: "which constraints win when not all can be met", text: "Constraints of priority 1 are met first; priority 2 acts in the null space of priority 1, and so on. Within a level, the weights Wy trade constraints off." },
  supervisor: { term: "Supervisor", short: "runs the skill's FSMs and turns their actions into changes of the tasks", text: "The supervisor steps the application, iTaSC and task FSMs each tick, delivers events, evaluates monitors and executes actions (activate a task, set a gain, start a generator)." },
  skill: { term: "Skill", short: "a configuration and coordination of tasks, written as FSMs on three levels", text: "A skill is the behaviour of the application: the application FSM, the iTaSC FSM whose Running state holds the composite-task FSM, and one FSM per task. States react to events; actions change the tasks." },
  task: { term: "Task", short: "a VKC with its CC(s): one thing the robots must do", text: "A task pairs a virtual kinematic chain with constraint-controllers on its coordinates, and a task FSM that switches them on and off and starts their trajectory generators." },
  "composite task": { term: "Composite task", short: "the FSM that coordinates the tasks of an application", text: "The composite-task FSM runs inside the iTaSC FSM's Running state. Its states send events that the task FSMs react to, for example TraceFigureOnTable → TraceFigureOnTableAndBarrel → HoldStill." },
  event: { term: "Event", short: "a name that moves the FSMs", text: "Events are raised by actions (send), monitors, the lifecycle and the user (external events). The supervisor delivers one at a time to every machine, application first." },
  monitor: { term: "Monitor", short: "a condition that raises an event when it becomes true", text: "For example 'error(CC_LaserOnTable) < 0.001 for 0.5 s' raises e_circleOnTrack once the circle is tracked within 1 mm for half a second." },
  "trajectory generator": { term: "Trajectory generator", short: "produces the desired values yd and ẏd of a CC", text: "Setpoint, trapezoidal profile, line, circle, polygon, sine: started by a task's FSM, it feeds the CC each tick." },
};

const OPEN_EVENT = "itasc-glossary-open";

/** Open the glossary at an entry (listened to by <GlossaryPanel>). */
export function openGlossary(id: string): void {
  window.dispatchEvent(new CustomEvent(OPEN_EVENT, { detail: id }));
}

/** A term of the iTaSC vocabulary: the definition on hover, the glossary entry on click. */
export function Term({ term, children }: { term: string; children?: ReactNode }) {
  const entry = GLOSSARY[term.toLowerCase()];
  if (!entry) return <>{children ?? term}</>;
  return (
    <span className="term" title={`${entry.term}: ${entry.short} (click for the glossary)`} data-term={term.toLowerCase()}
      onClick={(e) => { e.stopPropagation(); openGlossary(term.toLowerCase()); }}>
      {children ?? entry.term}
    </span>
  );
}

/** The glossary as a panel, opened by any <Term> (or the toolbar), closed with ✕. */
export function GlossaryPanel() {
  const [open, setOpen] = useState<string | null>(null);
  useEffect(() => {
    const onOpen = (e: Event) => setOpen((e as CustomEvent<string>).detail || "scene");
    window.addEventListener(OPEN_EVENT, onOpen);
    return () => window.removeEventListener(OPEN_EVENT, onOpen);
  }, []);
  useEffect(() => { if (open) document.getElementById(`glossary-${open}`)?.scrollIntoView({ block: "nearest" }); }, [open]);
  if (!open) return null;
  return (
    <div className="glossary" role="dialog" aria-label="Glossary" data-testid="glossary">
      <div className="glossary-head"><b>iTaSC glossary</b><button className="small" onClick={() => setOpen(null)} aria-label="close">✕</button></div>
      <dl>
        {Object.entries(GLOSSARY).map(([id, g]) => (
          <div key={id} id={`glossary-${id}`} className={id === open ? "glossary-entry current" : "glossary-entry"} data-testid={`glossary-${id}`}>
            <dt>{g.term}{g.symbol ? <span className="muted"> — {g.symbol}</span> : null}</dt>
            <dd><i>{g.short}.</i> {g.text}</dd>
          </div>
        ))}
      </dl>
    </div>
  );
}
