// The iTaSC vocabulary, in one place: <Term term="vkc">VKC</Term> anywhere in the studio shows
// the definition on hover and opens the glossary at that entry on click.
import { useEffect, useState, type ReactNode } from "react";

export interface GlossaryEntry { term: string; short: string; text: string; symbol?: string }

/** The glossary (from the iTaSC 2.0 manual), keyed by a lower-case id. */
export const GLOSSARY: Record<string, GlossaryEntry> = {
  scene: { term: "Scene", short: "the world: robots, objects and their object frames", text: "The scene holds every robot and object with its pose in the world frame, and the object frames attached to them. Each tick it computes every object frame's pose T_world_o and Jacobian from the robots' joint positions q." },
  "object frame": { term: "Object frame", short: "a frame on a robot link or an object, where a task acts", text: "A frame rigidly attached to a segment (link) of a robot or an object, at a fixed offset. Tasks are specified between two object frames o1 and o2 (for example the tool tip and a frame on the table)." },
  vkc: { term: "VKC (virtual kinematic chain)", short: "a chain of virtual joints from o1 to o2: its joints are the feature coordinates", symbol: "χf", text: "The virtual kinematic chain closes the loop robot → o1 → … → o2 → world. Its joints χf are the feature coordinates: the relative motion of o2 with respect to o1 expressed in numbers a task can constrain (x, y, z, distances, angles). Its Jacobian Jf maps χ̇f to the relative twist; the loop closure gives χ̇f = Jf⁻¹ J_rel q̇." },
  "feature coordinates": { term: "Feature coordinates", short: "the VKC's joint values χf", symbol: "χf", text: "The joint values of the virtual kinematic chain: the task-relevant relative position and orientation between the two object frames." },
  "uncertainty coordinates": { term: "Uncertainty coordinates", short: "unknown geometry the task estimates", symbol: "χu", text: "Coordinates of the scene that are not known exactly (an object's position on the table, a robot base). They enter the loop closure through Ju and are estimated from measurements z = h(q, χf, χu)." },
  im: { term: "IM (interaction model)", short: "like a VKC, but gives H directly instead of Jf⁻¹", symbol: "χ̇f = H q̇", text: "An interaction model relates the task's coordinates to the robots' motion where no virtual chain of joints describes it (a contact, a force interaction): it provides H of χ̇f = H q̇ directly, while a VKC provides Jf and the loop closure gives H = Jf⁻¹ J_rel. A task is a VKC or an IM with its CC(s). The studio's examples use VKCs only." },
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
  output: { term: "Output y", short: "what a CC constrains: feature coordinates and/or joints", symbol: "y = Cf χf + Cq q", text: "The outputs of a constraint-controller are chosen feature coordinates of its VKC (Cf selects them) and/or robot joints (Cq). Units: m for translations and distances, rad for angles and revolute joints." },
  "desired value": { term: "Desired value yd, ẏd", short: "where the trajectory generator wants the outputs now, and how fast they move there", symbol: "yd, ẏd", text: "Each tick the CC samples its trajectory generator at the task's time: yd is the desired output value, ẏd its rate (the feed-forward of the control law). Without a running generator the CC holds yd where the outputs were." },
  "ydot desired": { term: "Desired output velocity ẏ°d", short: "what the CC asks the solver for", symbol: "ẏ°d = ẏd + Kp (yd − y)", text: "The control law of a CC: the feed-forward ẏd plus the gain Kp times the error yd − y (angles wrapped to [−π, π), optionally clipped by max_error). The solver looks for joint velocities with A q̇ = ẏ°d. With uncertain objects the feed-forward −B χ̂̇u is subtracted." },
  kp: { term: "Kp (gain)", short: "how fast a CC pulls its error to zero", symbol: "Kp [1/s]", text: "The proportional gain of the CC's control law. With the constraint met exactly, the error decays as e(t) = e(0) exp(−Kp t): Kp = 10 1/s halves it in about 70 ms. Live-tunable in the inspector." },
  a: { term: "A (task Jacobian)", short: "the rows that map joint velocities to output velocities", symbol: "A = Cq + Cf H", text: "A q̇ = ẏ: row i says how fast output i changes per unit joint velocity (units: [y]/[q], e.g. m/rad). From the loop closure, χ̇f = H q̇ with H = Jf⁻¹ J_rel, so a CC's rows are A = Cq + Cf H (the notes write Cq − Cf Jf⁻¹ Jq). All CCs of one priority are stacked into that level's A." },
  jf: { term: "Jf (chain Jacobian)", short: "how the VKC's tip o2 moves when the feature coordinates change", symbol: "Jf (6 × nf)", text: "The Jacobian of the virtual kinematic chain at its tip o2, in o2's frame: T(χf + δ) ≈ T(χf) exp(Jf δ). Its rows are the twist components vx, vy, vz [m/s] and ωx, ωy, ωz [rad/s] per unit rate of each feature coordinate. Near a chain singularity Jf loses rank and its inverse is damped." },
  h: { term: "H", short: "feature velocities from joint velocities", symbol: "χ̇f = H q̇, H = Jf⁻¹ J_rel", text: "The loop closure Jf χ̇f = J_rel q̇ solved for χ̇f. J_rel is the relative twist of o2 with respect to o1 (in o2) as a function of q̇, from the robots' object-frame Jacobians." },
  wy: { term: "Wy (output weights)", short: "how much each output counts within its priority level", symbol: "Wy = Wy_global · Wy_local", text: "Diagonal weights of the outputs in the solver's cost ‖Ly (A q̇ − ẏ°d)‖², Wy = Lyᵀ Ly. Wy_global switches a whole CC on (1) and off (0, the default in iTaSC 2.0) and is ramped by the skills; Wy_local weighs its outputs against each other." },
  wq: { term: "Wq (joint weights)", short: "how expensive each joint's motion is", symbol: "Wq = Lqᵀ Lq", text: "The solver picks, among equally good joint velocities, the one of smallest ‖Lq q̇‖: a larger weight means the joint moves less. The WDLS solver works in scaled joints z = Lq q̇, where the levels' contributions are orthogonal." },
  "loop closure": { term: "Loop closure", short: "robot → o1 → VKC → o2 → world must close", symbol: "T(χf) = T_o1_o2(q)", text: "The VKC's pose at its feature coordinates must equal the relative pose of its object frames. Each tick χf is predicted (χf += dt · χ̇f) and corrected by Newton steps χf ← χf + Jf⁻¹ log6(T(χf)⁻¹ T_o1_o2); the residual ‖log6(·)‖ left afterwards (tolerance 1e-10) shows how well the loop is closed." },
  "null space": { term: "Null space (priorities)", short: "what a level leaves free for the lower levels", symbol: "A_h Δq̇_k = 0 (h < k)", text: "Level k acts only in the null space of the higher levels: its contribution Δq̇_k does not change their output velocities (A_h Δq̇_k ≈ 0). The WDLS solver keeps a basis of the remaining null space and projects each level into it; the teaching mode shows ‖Ly_h A_h Δq̇_k‖ for every pair of levels." },
  contribution: { term: "Contribution of a level", short: "what one priority level added to the joint velocities", symbol: "Δq̇_k = q̇(1..k) − q̇(1..k−1)", text: "The joint velocities solved with levels 1..k minus those with levels 1..k−1; the contributions of all levels add up to the q̇ of the tick. A level whose rows are all switched off contributes nothing." },
  "range output": { term: "Range output", short: "an output kept inside [ymin, ymax] instead of at a value", symbol: "K (ymin − y) ≤ ẏ ≤ K (ymax − y)", text: "An inequality: inside its range it asks nothing; at the edge its bounds push it back. The QP solvers enforce it; WDLS switches it off inside the range and makes it an equality toward the nearest bound outside." },
  "missed deadlines": { term: "Missed deadlines", short: "how often a control tick finished late or was skipped", text: "The control loop should tick once per period, 1/rate_hz (2 ms at 500 Hz). A tick is late when it finishes after its deadline (its slot plus one period), because the computer was busy (other programs, the 3D view drawn without a graphics card); after a longer stall the lost slots are skipped. The figure is late ticks plus skipped slots over all slots. On a real robot a missed deadline is a late command; in the studio's simulation each tick still advances time by exactly one period, so the simulated motion is the same, it only runs slower than the clock on the wall. A few % is fine for trying things out; 30–70 % means a busy computer: close other programs, hide the 3D view, or lower rate_hz." },
  tick: { term: "Tick", short: "one control period: scene, VKCs, CCs, solver, robots", text: "At rate_hz (500 Hz in the examples) the application reads q, computes the object frames, closes every VKC's loop, evaluates every CC (y, yd, ẏ°d, its rows of A), solves the priority levels for q̇ and lets the (simulated) robots apply it for dt." },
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
